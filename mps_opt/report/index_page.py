"""The report page ``index.md``: setup (inputs, design), run counts, the optimum stated plainly (also when
nothing passes the filter), standard vs optimum, both diverged-run policies, surface diagnostics, figures,
Pareto runs and the runs table. Sections are an ordered tuple of functions, each returning Markdown."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from mps_opt.report.context import ReportContext
from mps_opt.report.profile_figures import sampling, sampling_text
from mps_opt.report.style import display
from mps_opt.report.tables import fmt, frame_table, md_table, names_text, point_text
from mps_opt.analysis.binding import binding_table
from mps_opt.analysis.tables import trust_notes
from mps_opt.analysis.select import parse_thresholds
from mps_opt.analysis.study_analysis import METRICS, passes_filter

__all__ = ["render_index", "SECTIONS", "RUNS_TABLE_LIMIT"]

RUNS_TABLE_LIMIT = 60
"""Runs tables longer than this show the best runs by score only (the full table is results.parquet)."""


def _setup(ctx: ReportContext) -> str:
    s = ctx.analysis.study
    if s.levels is not None:
        design = "full grid, " + "; ".join(f"{n} levels {', '.join(f'{v:g}' for v in lv)}"
                                           for n, lv in s.levels.items())
    elif s.design == "points":
        design = "points " + ", ".join("(" + ", ".join(f"{v:g}" for v in p) + ")" for p in s.points)
    else:
        design = f"{s.design}, {s.design_size} points, seed {s.seed}"
    fixed = ", ".join(f"`{k} = {v}`" for k, v in s.set.items()) or "none"
    thresholds = ", ".join(f"`{k} {v}`" for k, v in ctx.analysis.thresholds.items())
    return "\n".join([
        f"# Study `{s.name}`", "", s.description, "",
        "## Setup", "",
        f"- scene `{s.scene}`; resolutions (d/h): {', '.join(r.label for r in ctx.analysis.resolutions)}",
        f"- inputs: {'; '.join(a.describe() for a in s.axes)}",
        f"- design: {design} ({len(s.points)} points per resolution)",
        "- standard point (the scene's defaults): "
        + (point_text(s.axes, s.standard, plain=True) if s.standard else "outside the study's ranges"),
        f"- fixed overrides: {fixed}",
        f"- filter thresholds: {thresholds} (max_velocity in units of sqrt(g h))",
        f"- surfaces: {'Kriging, primary diverged policy `' + s.surrogate.diverged_policy + '`' if s.surrogate.fit else 'not fitted'}",
        f"- solver version `{ctx.summary.get('solver_version', '?')}`; study file `{s.source}`",
    ])


def _compute_text(s) -> str:
    """What the study cost to compute, summed over every record in the directory (resumes included)."""
    c = s.get("compute") or {}
    if not c.get("runs"):
        return ""
    return (f" Compute spent on the study's {c['runs']} runs (design, held-out and figure re-runs, whenever they "
            f"ran): {c['run_s'] / 60:.1f} min of run time, {c['cpu_s'] / 60:.1f} CPU min in the time loops.")


def _runs(ctx: ReportContext) -> str:
    s = ctx.summary
    fr = s.get("figure_runs") or {}
    lines = ["## Runs", "",
             f"{s['runs_total']} design runs: {s['runs_computed']} computed now, {s['runs_reused']} reused from "
             f"the store, {s.get('runs_missing', 0)} missing; {s['runs_diverged']} diverged, "
             f"{s.get('runs_failed', 0)} failed. Figure re-runs (counted apart): {fr.get('total', 0)} "
             f"({fr.get('computed', 0)} computed, {fr.get('reused', 0)} reused). "
             f"This invocation took {fmt(s.get('wall_s'), 3)} s of wall time.{_compute_text(s)}"]
    bad = ctx.analysis.results[ctx.analysis.results["status"] != "ok"]
    if not bad.empty:
        lines += ["", "Runs that did not finish ok:", "",
                  frame_table(bad, ["dim", "dh", *ctx.analysis.inputs, "status", "reason"], limit=30)]
    return "\n".join(lines)


def _failing(ctx: ReportContext, optimum: Mapping[str, Any]) -> str:
    """Which thresholds the surfaces miss at a point, per resolution."""
    main = ctx.analysis.main
    notes = []
    for res, by in main.optimum_metrics.items():
        missed = [f"{t.objective} = {fmt(by[t.objective]['mean'], 3)} (needs {t.op} {t.value:g})"
                  for t in parse_thresholds(ctx.analysis.thresholds)
                  if t.objective in by and not t.satisfied(by[t.objective]["mean"])]
        if missed:
            notes.append(f"{res}: " + "; ".join(missed))
    return "; ".join(notes)


def _optimum(ctx: ReportContext) -> str:
    main = ctx.analysis.main
    if main is None:
        return "## Result\n\nNo response surfaces were fitted for this study, so there is no optimum."
    o = main.optimum
    axes = ctx.axes
    head = ["## Result", ""]
    if o["feasible"]:
        head.append(f"**Optimum {names_text(axes)} = {point_text(axes, o)}**: every threshold is met "
                    f"at every resolution (policy `{main.policy}`); P(feasible) = {o['p_feasible']:.2f} "
                    f"(minimum over resolutions).")
    else:
        head.append(f"**No {names_text(axes)} passes all thresholds at every resolution** (policy "
                    f"`{main.policy}`). The point reported, {point_text(axes, o)}, is the one of highest "
                    f"P(feasible) = {o['p_feasible']:.2g}, and it is **not feasible**: "
                    f"{_failing(ctx, o) or 'the surfaces miss a threshold there'}.")
    head += ["", f"Rule: {o['rule']}."]
    r = ctx.analysis.region
    if r is not None:
        spread = "; ".join(f"{n} {lo:.3g}-{hi:.3g}" for n, (lo, hi) in r["bounds"].items())
        head += ["", f"**As a region** ({r['draws']} joint posterior draws of the noise-free "
                 f"{ctx.analysis.study.select.score} surfaces): the point above is the best with probability "
                 f"{r['p_point']:.2f} (highest of any point {r['p_best_max']:.2f}); the 95 % credible set holds "
                 f"{r['set_size']} of {r['feasible_nodes']} feasible grid points ({r['set_fraction']:.0%}), "
                 f"spanning {spread}. Points in that set cannot be told apart from the best by these data."]
    return "\n".join(head)


def _comparison(ctx: ReportContext) -> str:
    a = ctx.analysis
    main = a.main
    std = a.standard
    fig = {n: (d.get("record") or {}).get("metrics") or {} for n, d in ctx.figure_data.items()}
    objectives = [m for m in METRICS if m in a.results.columns]
    standard = a.study.standard
    headers = ["resolution", "metric",
               f"standard {point_text(ctx.axes, standard, plain=True)} run" if standard else "standard run"]
    if main is not None:
        headers.append("optimum: surface mean +- std")
    rows = []
    for res in a.resolutions:
        for m in objectives:
            row: list[Any] = [res.label, display(m), (std.get(res.label) or {}).get("metrics", {}).get(m)]
            if main is not None:
                pred = main.optimum_metrics.get(res.label, {}).get(m)
                row.append("-" if pred is None else f"{fmt(pred['mean'], 3)} +- {fmt(pred['std'], 2)}")
            rows.append(row)
    text = ["## Standard vs optimum", "", md_table(headers, rows)]
    if fig:
        finest = a.finest.label
        names = [n for n in ("standard", "optimum") if n in fig]
        labels = {n: ctx.figure_data[n]["labels"] for n in names}
        how = "; ".join(dict.fromkeys(sampling_text(sampling(ctx.figure_data[n])) for n in names))
        text += ["", f"Figure re-runs at {finest} (measured; {how}):", "",
                 md_table(["metric", *[f"{n} {point_text(ctx.axes, labels[n], plain=True)}" for n in names]],
                          [[display(m), *[fig[n].get(m) for n in names]] for m in objectives])]
    elif main is not None and a.study.report.figure_runs:
        text += ["", "Figure re-runs are not available (run the sweep to make them; `report` never simulates)."]
    return "\n".join(text)


def _policies(ctx: ReportContext) -> str:
    a = ctx.analysis
    if not a.policies:
        return ""
    res = [r.label for r in a.resolutions]
    rows = []
    for p in a.policies.values():
        o = p.optimum
        rows.append([p.policy + (" (primary)" if p.policy == a.primary else ""),
                     *[f"{p.areas[r]:.1%}" for r in res], f"{p.areas['intersection']:.1%}",
                     point_text(ctx.axes, o), o["feasible"], o["p_feasible"]])
    return "\n".join([
        "## Diverged-run policies", "",
        "`clip`: a diverged run takes the objective's clip / diverged value and every value is capped at clip. "
        "`mask`: diverged runs are left out of the surfaces and a GP classifier's P(stable) multiplies "
        "P(feasible) (and must be >= 0.5 in the feasible mask).", "",
        md_table(["policy", *[f"feasible area {r}" for r in res], "intersection", "optimum", "feasible",
                  "P(feasible)"], rows)])


def _binding(ctx: ReportContext) -> str:
    """Does the filter bind: feasible shares per resolution and the thresholds active at the optimum."""
    b = ctx.analysis.binding
    if not b:
        return ""
    active = b["active"]
    smallest = min((r["surface_feasible"], label) for label, r in b["resolutions"].items())
    if active:
        verdict = f"Active at the optimum (dropping it moves the optimum): **{', '.join(active)}**."
    elif smallest[0] < 0.999:
        verdict = (f"**No threshold is active at the optimum**: they cut the feasible region (to "
                   f"{smallest[0]:.0%} of the surface at {smallest[1]}) but the score's best point already "
                   "meets them, so dropping any one leaves the optimum where it is.")
    else:
        verdict = ("**The filter does not bind**: every threshold holds on the whole surface, so the optimum "
                   "is the score's best point.")
    table = binding_table(b)
    return "\n".join(["## Does the filter bind?", "",
                      frame_table(table, list(table.columns)), "",
                      "Shares of the runs (measured) and of the surface grid (surface means) that meet every "
                      "threshold, and each threshold alone. " + verdict])


def _holdout(ctx: ReportContext) -> str:
    """Held-out validation: pooled coverage of the 95 % band and errors per objective."""
    h = ctx.analysis.holdout
    if not h:
        return ""
    p = h["pooled"]
    if not p["n"]:
        return (f"## Held-out validation\n\n{h['runs']} held-out runs, none usable yet "
                f"({h['ok']} ok): rerun the sweep to compute them.")
    verdict = ("meets" if p["meets_goal"] else "**misses**") + f" the goal {p['goal'][0]:.0%}-{p['goal'][1]:.0%}"
    rows = [[name, o["n"], f"{o['coverage']:.0%}", fmt(o["rmse"], 3), f"{o['median_abs_rel_error']:.1%}"]
            for name, o in h["objectives"].items()]
    rows.append(["pooled", p["n"], f"{p['coverage']:.0%}", "", ""])
    return "\n".join([
        "## Held-out validation", "",
        f"{h['runs']} runs at off-design points ({h['ok']} ok; Latin hypercube, [validate] seed), never fitted: "
        f"{p['covered']} of {p['n']} observations inside the surfaces' 95 % predictive band ({p['coverage']:.0%}, "
        f"which {verdict}). The band includes the fitted run-to-run noise.", "",
        md_table(["objective", "n", "coverage of the 95 % band", "RMSE", "median |error| / value"], rows)])


def _diagnostics(ctx: ReportContext) -> str:
    d = ctx.analysis.diagnostics
    if d.empty:
        return ""
    lines = ["## Surface diagnostics (leave-one-out)", "",
             frame_table(d, ["policy", "resolution", "objective", "log", "n_used", "n_diverged", "q2", "rmse",
                             "noise_share", *[f"length_scale_{n}" for n in ctx.analysis.inputs], "bounds_hit"]),
             "", "Length-scales are in units of each input's domain (the interval the surfaces map to [0, 1]). "
             "noise_share: the share of the surface's variance its GP puts in white noise; above 0.5 (or Q2 < 0.5) "
             "the surface is noise-dominated and its minimum is weak evidence of a best point."]
    weak = trust_notes(d)
    if weak:
        lines += ["", "Surfaces whose minimum is weak evidence: " + "; ".join(weak) + "."]
    return "\n".join(lines)


def _warnings(ctx: ReportContext) -> str:
    if not ctx.analysis.warnings:
        return ""
    return "\n".join(["## Warnings", "", *[f"- {w}" for w in ctx.analysis.warnings]])


def _pareto(ctx: ReportContext) -> str:
    p = ctx.analysis.pareto
    if p.empty:
        return ""
    senses = ", ".join(f"{k} ({v})" for k, v in ctx.analysis.study.select.pareto.items())
    return "\n".join(["## Pareto runs", "", f"Non-dominated ok runs per resolution over {senses}.", "",
                      frame_table(p, limit=RUNS_TABLE_LIMIT)])


def _runs_table(ctx: ReportContext) -> str:
    a = ctx.analysis
    df = a.results.assign(passes=passes_filter(a.results, a.thresholds))
    score = a.study.select.score
    cols = ["dim", "dh", *a.inputs, "status", *[m for m in METRICS if m in df.columns], "passes",
            "timings.wall_s"]
    note = ""
    if len(df) > RUNS_TABLE_LIMIT and score in df.columns:
        df = df.sort_values(score).head(RUNS_TABLE_LIMIT)
        note = f" (the {RUNS_TABLE_LIMIT} runs of lowest {score}; all runs are in `results.parquet`)"
    return "\n".join([f"## Runs table{note}", "", frame_table(df, cols)])


def _files(ctx: ReportContext) -> str:
    return "\n".join(["## Files", "",
                      "- `../config.toml`: the resolved study; `../records/`: one JSON record per run",
                      "- `../results.parquet`: one row per design; `../surrogates.pkl`: fitted surfaces",
                      "- `../summary.json`: the numbers of this page; `../figure-runs/`: re-runs with VTU"])


SECTIONS: tuple[Callable[[ReportContext], str], ...] = (
    _setup, _runs, _optimum, _comparison, _policies, _binding, _holdout, _diagnostics, _warnings,
)
TAIL: tuple[Callable[[ReportContext], str], ...] = (_pareto, _runs_table, _files)


def render_index(ctx: ReportContext, figures: Sequence[tuple[str, str, str]]) -> str:
    """index.md text; ``figures`` are (png name, title, caption) in page order."""
    parts = [s(ctx) for s in SECTIONS]
    if figures:
        parts.append("## Figures")
        for png, title, caption in figures:
            parts.append(f"### {title}\n\n![{title}]({png})\n\n{caption}")
    parts += [s(ctx) for s in TAIL]
    return "\n\n".join(p for p in parts if p) + "\n"
