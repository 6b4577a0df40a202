"""A robust-calibration study end to end (``kind = "robust"``, mps_opt.study.robust): each member study runs into
its own folder OUT/<label> as the study it is (resumable, its own report), then the members' stored surfaces are
combined on a common grid (mps_opt.analysis.robust) into OUT/robust_summary.json and OUT/report/index.md with the
region figure. ``report OUT`` redoes the combination from the members' stored surfaces; nothing is simulated."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from mps_opt.analysis.robust import MemberSurfaces, RobustResult, combine
from mps_opt.analysis.study_analysis import make_grid
from mps_opt.analysis.surrogates_file import load_surrogates
from mps_opt.analysis.tables import POOR_Q2
from mps_opt.study.definition import StudyError
from mps_opt.study.robust import RobustStudy, load_robust, robust_to_dict

__all__ = ["run_robust", "report_robust", "SUMMARY_NAME"]

CONFIG_NAME = "config.toml"
SUMMARY_NAME = "robust_summary.json"


def write_config(r: RobustStudy, out: Path) -> None:
    """The robust study with each member pointing at its run folder's resolved config.toml."""
    refs = {m.label: f"{m.label}/{CONFIG_NAME}" for m in r.members}
    header = f"# Resolved robust study {r.name!r} (from {r.source}); `python -m mps_opt.sweep report DIR` re-renders.\n"
    tmp = out / f".{CONFIG_NAME}.tmp"
    tmp.write_text(header + tomli_w.dumps(robust_to_dict(r, refs)), encoding="utf-8")
    tmp.replace(out / CONFIG_NAME)


def run_robust(r: RobustStudy, out: Path, kind: str, workers: int, scheduler: str | None = None,
               progress: bool | str = True) -> dict[str, Any]:
    """Run every member (missing runs only) into OUT/<label>, then combine; returns the robust summary."""
    from mps_opt.sweep.pipeline import SweepOptions, run_study

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    for m in r.members:
        run_study(m.study, SweepOptions(out=out / m.label, kind=kind, workers=workers, scheduler=scheduler,
                                        progress=progress))
    write_config(r, out)
    return _combine_and_report(r, out, t0, "sweep")


def report_robust(out: Path) -> dict[str, Any]:
    """Re-combine a finished robust study's members from their stored surfaces (config.toml of OUT)."""
    t0 = time.perf_counter()
    if not (out / CONFIG_NAME).is_file():
        raise StudyError(f"{out}: not a study directory (no {CONFIG_NAME})")
    return _combine_and_report(load_robust(out / CONFIG_NAME), out, t0, "report")


def _member_inputs(r: RobustStudy, out: Path) -> tuple[list[MemberSurfaces], dict[str, dict]]:
    members, info = [], {}
    for m in r.members:
        d = out / m.label
        summary_path = d / "summary.json"
        if not summary_path.is_file():
            raise StudyError(f"{d}: member {m.label!r} has no summary.json; run the robust study first")
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        name = summary.get("surrogates_file") or "surrogates.pkl"
        if not (d / name).is_file():
            raise StudyError(f"{d}: member {m.label!r} has no fitted surfaces ({name})")
        payload = load_surrogates(d, name)
        pol = payload["policies"][payload["primary"]]
        own = (summary.get("optimum") or None)
        own = {k: own[k] for k in r.inputs} if own and all(k in own for k in r.inputs) else None
        members.append(MemberSurfaces(label=m.label, surfaces=pol["surfaces"], stability=pol["stability"],
                                      thresholds=dict(m.study.filter), score=m.study.select.score, own_optimum=own))
        compute = summary.get("compute") or {}
        info[m.label] = {"study": m.study.name, "ref": m.ref, "dir": str(d), "thresholds": dict(m.study.filter),
                         "score": m.study.select.score, "design": m.study.design,
                         "resolutions": sorted(pol["surfaces"]),
                         "runs": int(summary.get("runs_total") or 0)
                         + int((summary.get("holdout_runs") or {}).get("runs_total") or 0),
                         "run_s": compute.get("run_s"), "cpu_s": compute.get("cpu_s"),
                         "partial": bool(summary.get("partial")),
                         "constraint_q2": _constraint_q2(summary, m.study.filter)}
    return members, info


def _constraint_q2(summary: dict, thresholds) -> dict[str, dict[str, float]]:
    """Leave-one-out Q2 of each thresholded objective's surface per resolution (the member's primary policy),
    from its summary: a constraint whose Q2 is below POOR_Q2 draws a boundary the data do not support."""
    q2 = summary.get("surface_q2") or {}
    return {res: {k: float(v) for k, v in by.items() if k in thresholds and v is not None}
            for res, by in q2.items()}


def _weak_constraints(info: dict) -> list[str]:
    return [f"{res} {obj} (Q2 {q:.2f})" for res, by in sorted(info.get("constraint_q2", {}).items())
            for obj, q in by.items() if not q >= POOR_Q2]


def _combine_and_report(r: RobustStudy, out: Path, t0: float, mode: str) -> dict[str, Any]:
    members, info = _member_inputs(r, out)
    grid = make_grid(r.members[0].study, r.grid)
    res = combine(members, grid, r.score, r.inputs, r.axes)
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    figure = region_figure(r, grid, res, rep / "fig_robust_region.png")
    summary = {"study": r.name, "description": r.description, "mode": mode, "inputs": list(r.inputs),
               "score_member": r.score, "score": r.member(r.score).study.select.score, "grid": r.grid,
               "optimum": res.optimum, "areas": res.areas,
               "members": {k: {**info[k], **_jsonable(v)} for k, v in res.members.items()},
               "binding": [k for k, v in res.members.items() if v["binds"]],
               "runs": int(sum(v["runs"] or 0 for v in info.values())),
               "run_s": float(sum(v["run_s"] or 0.0 for v in info.values())),
               "figure": figure.name if figure else None, "wall_s": time.perf_counter() - t0}
    (out / SUMMARY_NAME).write_text(json.dumps(summary, indent=2, default=float), encoding="utf-8")
    (rep / "index.md").write_text(report_text(r, summary), encoding="utf-8")
    return summary


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return v


def _pt(o: dict, names) -> str:
    return "(" + ", ".join(f"{o[n]:.3g}" for n in names) + ")"


def report_text(r: RobustStudy, s: dict[str, Any]) -> str:
    """index.md of a robust study: the robust optimum, per member its region, constraints, binding and cost."""
    names = r.inputs
    o = s["optimum"]
    lines = [f"# Robust calibration `{r.name}`", "", r.description, "",
             f"Inputs {', '.join(names)}; {len(r.members)} members; the optimum minimises member "
             f"`{r.score}`'s {s['score']} (mean over its resolutions) among the points feasible for every member at "
             "every resolution (surface means against thresholds; mps_opt.analysis.robust).", ""]
    if o.get("feasible"):
        lines.append(f"**Robust optimum {_pt(o, names)}**: feasible for every member; robust region "
                     f"{s['areas']['robust']:.1%} of the square. Binding at the optimum: "
                     f"{', '.join(s['binding']) or 'none (the score member alone puts it there)'}.")
    else:
        lines.append(f"**No point is feasible for every member.** Best min P(feasible) {o.get('p_feasible', 0):.3g} "
                     f"at {_pt(o, names)}.")
    if "score" in o:
        lines.append(f"{s['score']} at the robust optimum {o['score']:.4g} against {o['score_at_own_optimum']:.4g} "
                     f"at `{r.score}`'s own optimum (the price of robustness).")
    lines += ["", "| member | study | thresholds | feasible share | own optimum | distance to robust | "
              "P(feasible) there | binds | cuts region | runs | run time |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for k, m in s["members"].items():
        th = ", ".join(f"{a} {b}" for a, b in m["thresholds"].items())
        run_t = m.get("run_s")
        cost = f"{run_t / 60:.1f} min" if isinstance(run_t, (int, float)) and math.isfinite(run_t) else "-"
        lines.append(f"| {k} | {m['study']} ({m['design']}, {', '.join(m['resolutions'])}) | {th} | {m['area']:.1%} | "
                     f"{_pt(m['own_optimum'], names)} | {m['distance_to_own']:.3f} | {m['p_at_robust']:.2f} | "
                     f"{'yes' if m['binds'] else 'no'} | {'yes' if m['cuts_region'] else 'no'} | {m['runs']} | {cost} |")
    lines += ["", "Distances in the unit square of the ranges; *binds*: without this member the optimum moves by more "
              "than one grid step; *cuts region*: without it the robust region is larger. Each member's own report: "
              "`<label>/report/index.md`.", ""]
    weak = {k: _weak_constraints(m) for k, m in s["members"].items()}
    if any(weak.values()):
        lines.append(f"**Poorly predicted constraints** (leave-one-out Q2 below {POOR_Q2:g}: the boundary they draw "
                     "is not supported by the runs and may be noise):")
        for k, w in weak.items():
            if w:
                effect = ("it moves the optimum: do not trust it before that surface is predictable"
                          if s["members"][k]["binds"] else "the optimum does not depend on this member "
                          "(it does not bind), but the region it cuts may be noise")
                lines.append(f"- `{k}`: {', '.join(w)}; {effect}.")
        lines.append("")
    if s.get("figure"):
        lines += [f"![robust region]({s['figure']})", ""]
    lines.append(f"All members: {s['runs']} runs, {s['run_s'] / 60:.1f} min of run time.")
    return "\n".join(lines) + "\n"


COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def region_figure(r: RobustStudy, grid, res: RobustResult, path: Path) -> Path | None:
    """Each member's feasible boundary, the robust region shaded, the robust and the members' own optima (2 inputs)."""
    if len(r.inputs) != 2:
        return None
    from matplotlib.lines import Line2D

    from mps_opt.report.style import label_axes, new_figure, save

    fig, axes = new_figure(1, 1, panel=(5.0, 4.2))
    ax = axes[0, 0]
    X, Y = grid
    ax.contourf(X, Y, res.region.astype(float), levels=[0.5, 1.5], colors=["0.85"])
    handles = [Line2D([], [], color="0.85", lw=8, label="robust region")]
    for i, (k, mask) in enumerate(res.masks.items()):
        c = COLOURS[i % len(COLOURS)]
        if mask.any() and not mask.all():
            ax.contour(X, Y, mask.astype(float), levels=[0.5], colors=[c], linewidths=1.5)
        own = res.members[k]["own_optimum"]
        ax.plot(own[r.inputs[0]], own[r.inputs[1]], marker="o", color=c, ms=6, ls="none")
        handles.append(Line2D([], [], color=c, marker="o", label=f"{k}: boundary, own optimum"))
    o = res.optimum
    ax.plot(o[r.inputs[0]], o[r.inputs[1]], marker="*", color="k", ms=14, ls="none")
    handles.append(Line2D([], [], color="k", marker="*", ls="none", ms=12, label="robust optimum"))
    label_axes(ax, f"{r.name}: feasible for every member", axes=r.axes)
    ax.legend(handles=handles, fontsize=7, loc="best")
    return save(fig, path)
