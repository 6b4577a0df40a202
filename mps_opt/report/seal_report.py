"""The `seal` report: which seal designs and muds keep muddy water out of the bearing cavity (docs/seal.md).

Per run (seal_table, report/seal_table.csv): the design (gap width, length, path length, head, labyrinth with its
count and depth), the mud (rheology, yield stress tau_y, static ratio S, Bingham number Bn), the start (run.seed;
empty = the perfect lattice), the ingress metrics of the seal scene (volume crossed into the cavity, in mm^2 per
unit depth and in particle volumes l0^2; deepest and final penetration of the front; when mud first reached the
cavity and when half the run's ingress was in, read from the record's `ingress` profile; whether and from when the
ingress was steady and its steady rate), the bath and cavity levels, the volume ratio and the cost (particles,
steps, us per particle-step, CPU s per simulated s by mps_opt.runs.results.cpu_rate).

The scatter (seal_scatter): at every design run more than once (jittered starts, run.seed) the spread max - min of
the ingress over its realisations, absolute and relative to their mean; the largest of each is the study's.

The effects (seal_effects, report/seal_effects.csv): among the lattice-start runs, for each factor (gap width,
labyrinth, mud, rotation) and each set of runs that differ only in it, every level's ingress minus the reference
level's (the narrowest gap, no labyrinth, the Newtonian mud or, without one, the lowest yield stress, the standing
or slowest roller). A difference counts as real when it exceeds the threshold
max(absolute scatter, relative scatter x the larger of the two ingresses, one particle volume l0^2): below one
particle volume a flux count sees nothing, and the scatter grows with the volume that got in.

Figures: ranking.png (designs ordered by ingress, one panel per mud, the replicated design's realisations marked)
and ingress_vs_time.png (volume crossed into the cavity against time, one panel per mud) when the records hold the
ingress profile. index.md states, with the numbers, whether gap shape and mud properties change ingress beyond
the scatter."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.report.case_studies import _md_table, register_report
from mps_opt.report.style import new_figure, save
from mps_opt.runs.results import CPU_RATE, LOOP_RATE, cpu_rate

NEWTONIAN = "Newtonian"
FACTORS = {"gap width": "gap_width_mm", "labyrinth": "labyrinth", "mud": "mud", "rotation": "swirl_speed_m_s"}
"""Factor of the effects table -> the design column that carries it."""
DESIGN = ("gap_width_mm", "gap_length_mm", "head_mm", "labyrinth", "mud", "swirl_speed_m_s", "l0_mm")
"""The columns that make a design point: runs equal in all of them are realisations of one point."""
TABLE_COLUMNS = ["group", "gap_width_mm", "gap_length_mm", "path_length_mm", "head_mm", "labyrinth", "mud",
                 "swirl_speed_m_s", "tau_y_pa", "static_ratio", "bingham", "seed", "status", "ingress_mm2", "ingress_particles",
                 "enters", "front_max_mm", "front_final_mm", "reaches_cavity_s", "half_ingress_s", "ingress_steady",
                 "steady_time_s", "ingress_rate_mm2_s", "bath_level_mm", "cavity_level_mm", "level_reached",
                 "volume_ratio",
                 "particles", "steps", "us_per_particle_step", "cpu_s_per_simulated_s"]


def _num(v) -> float:
    """A record value as float (None, text and missing -> NaN)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _mm(v) -> float:
    """m -> mm, rounded to 1 nm so a design read back from its parts (w/2 + head, ...) compares equal."""
    return round(1e3 * _num(v), 6)


def mud_label(info: dict, config: dict) -> str:
    """'Newtonian' for a Newtonian mud or one without yield stress, else 'Bingham tau_y 12.5 Pa' (its rheology)."""
    fluid = config.get("fluid") or {}
    tau = _num(info.get("yield_stress_pa", fluid.get("yield_stress")))
    rheology = str(fluid.get("rheology", "bingham"))
    if rheology == "newtonian" or not tau > 0.0:
        return NEWTONIAN
    return f"{rheology.replace('_', '-').title()} tau_y {tau:g} Pa"


def labyrinth_label(info: dict) -> str:
    """'none', or e.g. 'steps 2 x 1.5 mm'."""
    kind = str(info.get("labyrinth", "none"))
    if kind == "none":
        return kind
    return f"{kind} {int(_num(info.get('labyrinth_count')))} x {1e3 * _num(info.get('labyrinth_depth_m')):g} mm"


def swirl_speed(info: dict) -> float:
    """The roller's rim speed (m/s) where the model carries the swirl (the 2.5D section, the 3D slab), else 0: a
    plain section sees a standing roller whatever omega its record states."""
    return _num(info.get("rim_speed_m_s")) if info.get("swirl_carried") else 0.0


def first_time(t: np.ndarray, v: np.ndarray, level: float) -> float:
    """The first sample time at which v reaches level (NaN if never)."""
    hit = np.flatnonzero(np.asarray(v, dtype=float) >= level)
    return float(np.asarray(t, dtype=float)[hit[0]]) if hit.size else float("nan")


def ingress_series(rec: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """(t in s, volume crossed into the cavity in m^2) from the record's `ingress` profile, None without it."""
    prof = (rec.get("profiles") or {}).get("ingress") or {}
    if "t" not in prof or "cavity_inlet_crossed" not in prof:
        return None
    return np.asarray(prof["t"], dtype=float), np.array([_num(v) for v in prof["cavity_inlet_crossed"]])


def _costs(df: pd.DataFrame, recs: dict) -> pd.Series:
    """CPU s per simulated s of each row by cpu_rate: from the results table's timing columns, or (a table of
    labels only) from the records' timings."""
    tim = pd.DataFrame(index=df.index)
    for col in (CPU_RATE, LOOP_RATE):
        name = col.partition(".")[2]
        tim[col] = df[col] if col in df else [_num(((recs.get(k) or {}).get("timings") or {}).get(name))
                                              for k in df["key"]]
    return cpu_rate(tim)


def seal_table(df: pd.DataFrame, recs: dict) -> pd.DataFrame:
    """One row per run (module docstring), in the order: mud, gap width, labyrinth, seed."""
    cost = _costs(df, recs)
    rows = []
    for i, r in df.iterrows():
        rec = recs.get(r["key"]) or {}
        info, m, tm = rec.get("info") or {}, rec.get("metrics") or {}, rec.get("timings") or {}
        cfg = rec.get("config") or {}
        seed = (cfg.get("run") or {}).get("seed", rec.get("seed"))
        l0 = _num(info.get("l0"))
        ok = r["status"] == "ok"
        vol = _num(m.get("ingress_volume")) if ok else float("nan")
        row = {"key": r["key"], "group": r.get("group", ""), "status": r["status"],
               "gap_width_mm": _mm(info.get("gap_width_m")), "gap_length_mm": _mm(info.get("gap_length_m")),
               "path_length_mm": _mm(info.get("path_length_m")), "head_mm": _mm(info.get("head_m")),
               "labyrinth": labyrinth_label(info), "mud": mud_label(info, cfg),
               "swirl_speed_m_s": swirl_speed(info),
               "tau_y_pa": _num(info.get("yield_stress_pa")), "static_ratio": _num(info.get("static_ratio")),
               "bingham": _num(info.get("bingham")), "seed": "" if seed is None else str(int(seed)),
               "l0_mm": _mm(l0), "ingress_mm2": 1e6 * vol, "ingress_particles": vol / (l0 * l0),
               "enters": ("yes" if vol >= 0.5 * l0 * l0 else "no") if math.isfinite(vol) else "",
               "front_max_mm": 1e3 * _num(m.get("front_depth_max")),
               "front_final_mm": 1e3 * _num(m.get("front_depth_final")),
               "reaches_cavity_s": float("nan"), "half_ingress_s": float("nan"),
               "ingress_steady": "" if not ok else ("yes" if _num(m.get("ingress_steady")) == 1.0 else "no"),
               "steady_time_s": _num(m.get("ingress_steady_time_s")),
               "ingress_rate_mm2_s": 1e6 * _num(m.get("ingress_rate")),
               "bath_level_mm": 1e3 * _num(m.get("bath_level_m")), "cavity_level_mm": 1e3 * _num(m.get("cavity_level_m")),
               "level_reached": "",
               "volume_ratio": _num(m.get("volume_ratio")), "particles": _num(tm.get("particles")),
               "steps": _num(tm.get("steps")), "us_per_particle_step": _num(tm.get("us_per_particle_step")),
               "cpu_s_per_simulated_s": cost[i]}
        if ok and math.isfinite(row["bath_level_mm"]) and row["cavity_level_mm"] > 0.0:
            row["level_reached"] = "yes" if abs(row["bath_level_mm"] - row["cavity_level_mm"]) <= 1e3 * l0 else "no"
        series = ingress_series(rec) if ok else None
        if series is not None and math.isfinite(vol) and row["enters"] == "yes":
            t, crossed = series
            row["reaches_cavity_s"] = first_time(t, crossed, 0.5 * l0 * l0)
            row["half_ingress_s"] = first_time(t, crossed, 0.5 * vol)
        rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    order = table.assign(_newt=table["mud"] != NEWTONIAN, _tau=table["tau_y_pa"].fillna(0.0),
                         _lab=table["labyrinth"] != "none", _seed=table["seed"] != "")
    return order.sort_values(["_newt", "_tau", "gap_width_mm", "_lab", "labyrinth", "_seed", "seed"]).drop(
        columns=["_newt", "_tau", "_lab", "_seed"]).reset_index(drop=True)


def seal_scatter(table: pd.DataFrame) -> dict[str, Any]:
    """The run-to-run scatter of the ingress (module docstring): per replicated design its realisations; the
    study's absolute (mm^2) and relative scatter (NaN when no design ran twice)."""
    ok = table[table["status"] == "ok"]
    points = []
    for design, grp in ok.groupby(list(DESIGN), dropna=False):
        if len(grp) < 2:
            continue
        v = grp["ingress_mm2"].to_numpy(float)
        f = grp["front_max_mm"].to_numpy(float)
        mean = float(np.mean(v))
        points.append({**dict(zip(DESIGN, design)), "realisations": len(grp),
                       "seeds": ", ".join(f"seed {s}" if s else "lattice" for s in grp["seed"]), "ingress_mm2": v.tolist(),
                       "spread_mm2": float(np.ptp(v)), "relative": float(np.ptp(v)) / mean if mean > 0 else 0.0,
                       "front_max_mm": f.tolist(), "front_spread_mm": float(np.ptp(f))})
    return {"points": points, "abs_mm2": max((p["spread_mm2"] for p in points), default=float("nan")),
            "relative": max((p["relative"] for p in points), default=float("nan"))}


def _reference(factor: str, grp: pd.DataFrame, col: str) -> Any:
    """The level a factor's other levels are compared with: the narrowest gap, no labyrinth, the slowest (standing)
    roller, and the Newtonian mud, else (a study of yield-stress muds only) the mud of lowest yield stress."""
    levels = list(grp[col].unique())
    if factor == "gap width":
        return min(levels)
    if factor == "labyrinth":
        return "none" if "none" in levels else None
    if factor == "rotation":
        return min(levels)
    if NEWTONIAN in levels:
        return NEWTONIAN
    tau = pd.to_numeric(grp["tau_y_pa"], errors="coerce")
    return grp.loc[tau.idxmin(), col] if tau.notna().any() else None


def threshold(a: float, b: float, scatter: dict, particle_mm2: float) -> float:
    """The smallest ingress difference (mm^2) counted as real between ingresses a and b (module docstring)."""
    parts = [particle_mm2]
    if math.isfinite(scatter["abs_mm2"]):
        parts += [scatter["abs_mm2"], scatter["relative"] * max(a, b)]
    return max(parts)


def seal_effects(table: pd.DataFrame, scatter: dict) -> pd.DataFrame:
    """Each factor's effect on the ingress against the reference level, lattice starts only (module docstring)."""
    base = table[(table["status"] == "ok") & (table["seed"] == "")]
    rows = []
    for factor, col in FACTORS.items():
        others = [c for c in DESIGN if c not in (col, "l0_mm")]
        shown = [c for c in others if base[c].nunique(dropna=False) > 1]  # what the study varies
        for fixed, grp in base.groupby(others, dropna=False):
            ref = _reference(factor, grp, col)
            if ref is None or (grp[col] == ref).sum() != 1 or len(grp) < 2:
                continue
            r0 = grp[grp[col] == ref].iloc[0]
            for _, r in grp[grp[col] != ref].iterrows():
                a, b = float(r["ingress_mm2"]), float(r0["ingress_mm2"])
                lim = threshold(a, b, scatter, max(r["l0_mm"], r0["l0_mm"]) ** 2)
                fixed_text = ", ".join(_describe(c, v) for c, v in zip(others, fixed) if c in shown)
                rows.append({"factor": factor, "fixed": fixed_text,
                             "level": _level(col, r[col]), "reference": _level(col, ref), "ingress_mm2": a,
                             "reference_mm2": b,
                             "difference_mm2": a - b, "threshold_mm2": lim, "exceeds_scatter": abs(a - b) > lim,
                             "enters": r["enters"], "reference_enters": r0["enters"]})
    return pd.DataFrame(rows, columns=["factor", "fixed", "level", "reference", "ingress_mm2", "reference_mm2",
                                       "difference_mm2", "threshold_mm2", "exceeds_scatter", "enters",
                                       "reference_enters"])


LENGTHS = {"gap_width_mm": "w", "gap_length_mm": "L", "head_mm": "head"}


def _level(col: str, v) -> str:
    """A level as text: lengths with their unit ('4 mm'), the swirl's rim speed ('U 0.77 m/s'), the rest as it is."""
    if col == "swirl_speed_m_s":
        return f"U {v:.3g} m/s" if v > 0 else "standing"
    return f"{v:g} mm" if col in LENGTHS else str(v)


def _describe(col: str, v) -> str:
    """A fixed design attribute as text: 'w 3 mm', 'labyrinth none', 'Bingham tau_y 5 Pa', 'U 0.77 m/s'."""
    if col in LENGTHS:
        return f"{LENGTHS[col]} {v:g} mm"
    if col == "swirl_speed_m_s":
        return _level(col, v)
    return f"labyrinth {v}" if col == "labyrinth" else str(v)


# --------------------------------------------------------------------------------------------- figures


def _range(v: pd.Series, fmt: str = ".2g") -> str:
    """'a-b' of a series' finite values, or the one value."""
    v = v[np.isfinite(v)]
    lo, hi = format(v.min(), fmt), format(v.max(), fmt)
    return lo if lo == hi else f"{lo}-{hi}"


def _s(r) -> str:
    """', S 2.0' of a run with a yield stress, '' without one."""
    return f", S {r['static_ratio']:.2g}" if np.isfinite(r["static_ratio"]) else ""


def _muds(table: pd.DataFrame) -> list[str]:
    t = table.drop_duplicates("mud").assign(_newt=lambda d: d["mud"] != NEWTONIAN)
    return list(t.sort_values(["_newt", "tau_y_pa"])["mud"])


def _design_name(r) -> str:
    turning = f", U {r['swirl_speed_m_s']:.3g} m/s" if r.get("swirl_speed_m_s", 0.0) > 0 else ""
    return f"w {r['gap_width_mm']:g} mm, {r['labyrinth']}{turning}"


def _colour(labyrinth: str) -> str:
    """One colour per labyrinth kind, in both figures."""
    return {"none": "C0", "steps": "C1", "grooves": "C2"}.get(labyrinth.split(" ")[0], "C3")


def ranking_figure(table: pd.DataFrame, rep: Path) -> str | None:
    """Designs ordered by ingress (least at the top; dry ones by their front), one panel per mud, coloured by
    labyrinth; S beside each bar; the replicated design's realisations as open circles."""
    ok = table[table["status"] == "ok"]
    if ok.empty:
        return None
    muds = _muds(ok)
    fig, axes = new_figure(1, len(muds), panel=(3.6, 0.45 * ok.groupby("mud").size().max() + 1.4))
    for ax, mud in zip(axes[0], muds):
        sub = ok[ok["mud"] == mud]
        lattice = sub[sub["seed"] == ""].sort_values(["ingress_mm2", "front_max_mm"], ascending=False)
        y = np.arange(len(lattice))
        colours = [_colour(lab) for lab in lattice["labyrinth"]]
        ax.barh(y, lattice["ingress_mm2"], color=colours)
        top = float(np.nanmax(sub["ingress_mm2"])) if np.isfinite(sub["ingress_mm2"]).any() else 0.0
        top = top if top > 0.0 else 1.0  # every design dry: an axis of 1 mm^2
        for k, (_, r) in enumerate(lattice.iterrows()):
            note = f"S {r['static_ratio']:.2g}" if np.isfinite(r["static_ratio"]) else ""
            if r["enters"] != "yes":
                note = f"{note}  dry, front {r['front_max_mm']:.1f} mm".strip()
            reps = sub[(sub["seed"] != "") & (sub["gap_width_mm"] == r["gap_width_mm"])
                       & (sub["labyrinth"] == r["labyrinth"]) & (sub["swirl_speed_m_s"] == r["swirl_speed_m_s"])]
            right = max([r["ingress_mm2"], *reps["ingress_mm2"]]) if np.isfinite(r["ingress_mm2"]) else 0.0
            ax.text(right + 0.03 * top, k, note, va="center", fontsize=6)
            if len(reps):
                ax.plot(reps["ingress_mm2"], np.full(len(reps), k), "ko", mfc="none", ms=5,
                        label="jittered starts (run.seed)")
        ax.set_yticks(y)
        ax.set_yticklabels([_design_name(r) for _, r in lattice.iterrows()], fontsize=7)
        ax.set_xlim(0.0, 1.4 * top)
        ax.set_xlabel("ingress into the cavity (mm^2)")
        ax.set_title(mud, fontsize=8)
        ax.grid(alpha=0.3, axis="x")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="lower right")
    return str(save(fig, rep / "ranking.png").name)


def ingress_time_figure(table: pd.DataFrame, recs: dict, rep: Path) -> str | None:
    """Volume crossed into the cavity against time, one panel per mud; colour = labyrinth (as the ranking), line
    style = gap width, replicates dotted; None when no record holds the ingress profile."""
    ok = table[table["status"] == "ok"]
    have = [k for k in ok["key"] if ingress_series(recs.get(k) or {}) is not None]
    if not have:
        return None
    muds = _muds(ok)
    widths = sorted(ok["gap_width_mm"].dropna().unique())
    dashes = ["-", "--", "-.", ":"]
    fig, axes = new_figure(1, len(muds), panel=(3.6, 3.0))
    for ax, mud in zip(axes[0], muds):
        sub = ok[(ok["mud"] == mud) & ok["key"].isin(have)]
        for _, r in sub.iterrows():
            t, v = ingress_series(recs[r["key"]])
            lattice = r["seed"] == ""
            label = _design_name(r) + ("" if lattice else f" (seed {r['seed']})")
            style = dashes[widths.index(r["gap_width_mm"]) % len(dashes)] if r["gap_width_mm"] in widths else "-"
            ax.plot(t, 1e6 * v, style if lattice else ":", lw=1.2 if lattice else 0.9, label=label,
                    color=_colour(r["labyrinth"]), alpha=1.0 if lattice else 0.7)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("volume crossed into the cavity (mm^2)")
        ax.set_title(mud, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=5)
    return str(save(fig, rep / "ingress_vs_time.png").name)


# --------------------------------------------------------------------------------------------- text


def verdict(table: pd.DataFrame, effects: pd.DataFrame, scatter: dict) -> tuple[list[str], dict]:
    """The report's statements, with their numbers: the scatter, each factor's effect against it, the static
    screen, and whether the source's claim holds here."""
    lines, out = [], {}
    points = scatter["points"]
    if points:
        p = max(points, key=lambda q: q["spread_mm2"])
        vals = ", ".join(f"{v:.3g}" for v in p["ingress_mm2"])
        lines.append(f"* **Scatter.** {len(points)} design point(s) ran more than once; the widest: w "
                     f"{p['gap_width_mm']:g} mm, {p['labyrinth']}, {p['mud']} ({p['seeds']}): ingress {vals} mm^2, "
                     f"spread {p['spread_mm2']:.3g} mm^2 ({100 * p['relative']:.2g} % of the mean), front "
                     f"spread {p['front_spread_mm']:.2g} mm. A difference counts as real above max("
                     f"{scatter['abs_mm2']:.3g} mm^2, {100 * scatter['relative']:.2g} % of the larger ingress, one "
                     "particle volume l0^2).")
    else:
        lines.append("* **Scatter: not measured** (no design ran more than once); differences are judged against "
                     "one particle volume l0^2 only.")
    ok = table[table["status"] == "ok"]
    bad = table[table["status"] != "ok"]
    if len(bad):
        lines.append(f"* {len(bad)} run(s) did not finish ok: "
                     + "; ".join(f"{_design_name(r)}, {r['mud']}: {r['status']}" for _, r in bad.iterrows()) + ".")
    held = ok[ok["static_ratio"] < 1.0]  # NaN (no yield stress) is not held
    if len(held):
        wet = held[held["enters"] == "yes"]
        lines.append(f"* **Static screen S < 1:** {len(held)} run(s), {len(wet)} with ingress"
                     + (f" ({', '.join(_design_name(r) + ', ' + r['mud'] for _, r in wet.iterrows())})" if len(wet)
                        else f"; deepest front {held['front_max_mm'].max():.2g} mm into the gap")
                     + ".")
    for mud in _muds(ok):
        sub = ok[(ok["mud"] == mud) & (ok["seed"] == "")]
        if sub.empty:
            continue
        best, worst = sub.loc[sub["ingress_mm2"].idxmin()], sub.loc[sub["ingress_mm2"].idxmax()]
        dry = sub[sub["enters"] != "yes"]
        if len(dry) == len(sub):
            deep = sub.loc[sub["front_max_mm"].idxmax()]
            ratios = sub["static_ratio"]
            lines.append(f"* **{mud}:** dry in {f'every one of the {len(sub)} designs' if len(sub) > 1 else 'the one design'} "
                         f"(S {_range(ratios)}); deepest front {deep['front_max_mm']:.2g} mm "
                         f"of L = {deep['gap_length_mm']:g} mm ({_design_name(deep)}).")
            continue
        if len(sub) == 1:
            span = f"ingress {best['ingress_mm2']:.3g} mm^2 ({_design_name(best)}{_s(best)})"
        else:
            span = (f"ingress {best['ingress_mm2']:.3g} ({_design_name(best)}{_s(best)}) to "
                    f"{worst['ingress_mm2']:.3g} mm^2 ({_design_name(worst)}{_s(worst)})")
        full = sub[sub["level_reached"] == "yes"]
        half = sub["half_ingress_s"].dropna()
        note = (f"; {len(full)} filled the cavity to the bath's level (within l0: the ingress is then the vessels' "
                "share, not the seal's)" if len(full) else "")
        if len(half):
            note += f"; half of the ingress in by {_range(half, '.3g')} s"
        lines.append(f"* **{mud}:** {span}; {len(dry)} of {len(sub)} design(s) dry{note}.")
    for factor in FACTORS:
        e = effects[effects["factor"] == factor]
        if e.empty:
            continue
        n, k = len(e), int(e["exceeds_scatter"].sum())
        flips = e[e["enters"] != e["reference_enters"]]
        both_dry = int(((e["enters"] != "yes") & (e["reference_enters"] != "yes")).sum())
        big = e.loc[e["difference_mm2"].abs().idxmax()]
        out[factor] = {"comparisons": n, "exceed_scatter": k, "both_dry": both_dry, "flips_entry": len(flips),
                       "largest_difference_mm2": float(big["difference_mm2"])}
        flip_text = ""
        if len(flips):
            parts = []
            for (level, enters), g in flips.groupby(["level", "enters"], sort=False):
                where = ", ".join(f"[{f}]" for f in g["fixed"] if f) if len(g) <= 3 else f"{len(g)} designs"
                verb = "enters where" if enters == "yes" else "stays out where"
                ref_verb = "stays out" if enters == "yes" else "enters"
                parts.append(f"{level} {verb} {g['reference'].iloc[0]} {ref_verb} at {where or 'the one design'}")
            flip_text = f"; {len(flips)} turn entry on or off: " + "; ".join(parts)
        lines.append(f"* **{factor.capitalize()}** ({', '.join(dict.fromkeys(e['level']))} against "
                     f"{e['reference'].iloc[0]}): {k} of {n} comparison(s) differ by more than the threshold"
                     f"{f', {both_dry} with both dry' if both_dry else ''}{flip_text}; the largest difference "
                     f"{big['difference_mm2']:+.3g} mm^2 ({big['level']} against {big['reference']}, "
                     f"{big['fixed'] or 'the one design'}; threshold {big['threshold_mm2']:.3g} mm^2).")
    shape = sum(out.get(f, {}).get("exceed_scatter", 0) for f in ("gap width", "labyrinth"))
    mud = out.get("mud", {}).get("exceed_scatter", 0)
    out["gap_shape_changes_ingress"] = shape > 0 if ("gap width" in out or "labyrinth" in out) else None
    out["mud_changes_ingress"] = mud > 0 if "mud" in out else None
    out["rotation_changes_ingress"] = out["rotation"]["exceed_scatter"] > 0 if "rotation" in out else None

    def said(flag):
        return "not tested" if flag is None else ("yes" if flag else "no, not beyond the scatter")

    lines.append(f"* **The source's claim** (\"changing mud properties and gap shape guides a design that resists "
                 f"ingress\"): mud properties change ingress: {said(out['mud_changes_ingress'])}; gap shape (width, "
                 f"labyrinth) changes ingress: {said(out['gap_shape_changes_ingress'])}; the roller's rotation (the "
                 f"2.5D section against the standing roller) changes it: {said(out['rotation_changes_ingress'])} "
                 "(counts above).")
    return lines, out


@register_report("seal")
def seal_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """seal_table.csv, seal_effects.csv, ranking.png, ingress_vs_time.png and index.md (module docstring)."""
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    table = seal_table(df, recs)
    table[[c for c in ["key", *TABLE_COLUMNS, "l0_mm"] if c in table]].to_csv(rep / "seal_table.csv", index=False)
    scatter = seal_scatter(table)
    effects = seal_effects(table, scatter)
    effects.to_csv(rep / "seal_effects.csv", index=False)
    figs = [f for f in (ranking_figure(table, rep), ingress_time_figure(table, recs, rep)) if f]
    lines, found = verdict(table, effects, scatter)
    shown = table[[c for c in TABLE_COLUMNS if c in table]]
    turning = bool((pd.to_numeric(table["swirl_speed_m_s"], errors="coerce") > 0).any())
    section = ("2D meridional section through the seal's lowest point (docs/seal.md); ingress volumes are per unit "
               "depth of the section. " + (
                   "Runs with a rim speed U are the 2.5D section (the swirl carried on the section): the turning "
                   "roller's shear yields the mud in the gap; the others are a standing roller's statics."
                   if turning else "The yield stress is intact, so the Bingham statics are a standing roller's."))
    text = [f"# {camp.name}: muddy water into a roller seal gap, design screening", "", camp.description, "",
            section, "",
            "## What changes ingress", "", *lines, ""]
    if "ingress_vs_time.png" not in figs:
        text += ["(No record holds the `ingress` profile: no ingress-against-time figure.)", ""]
    text += ["## Runs", "", _md_table(shown), "", "## Effects against the reference level (lattice starts)", "",
             _md_table(effects) if len(effects) else "(no pair of runs differs in one factor only)", ""]
    text += [f"![{f}]({f})" for f in figs]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    return {"table": table.replace({np.nan: None}).to_dict(orient="records"),
            "effects": effects.replace({np.nan: None}).to_dict(orient="records"),
            "scatter": scatter, "verdict": found, "figures": figs}
