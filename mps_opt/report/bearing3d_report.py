"""The `bearing3d` report: the inclined 3D roller, weir against weir, and the fast-rotation oil ring.

Per run (table): weir, sense of rotation (+1 anticlockwise seen from the upper end), Fr_R, seed, the upper zone's
oil share at the start (the same oil charge sits differently around each weir) and the oil shares of the upper and
lower bearing zones (window means), the upper pool depth, the bore's coverage, the volume ratio and
the cost. The weir comparison per speed: each weir's upper share minus the plain bore's, against the run-to-run
scatter (the same case from a jittered start, run.seed); an effect counts only when it exceeds the scatter; the
spiral's effect split into pumping (half the forward-minus-reversed difference) and damming (the rest). The
ring check (runs of the group `ring`): the ring's inner radius by slice (axial zone) against lubrication
.ring_inner_radius, the residual RMS (/l0; also without the slices at the end covers) against cos(theta)/Fr_R. Figures: upper share against Fr_R per weir,
axial oil profiles (with the exact profile at rest), upper share against time, the ring profiles, and per run the
last state (records' final_fluid) as a VTU + PVD (ParaView) and a free-surface PNG (io.isosurface)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt import lubrication as lub
from mps_opt.report.case_studies import _md_table, register_report
from mps_opt.report.style import new_figure, save
from mps_opt.runs.results import cpu_rate
from mps_opt.scenes.axial_zone import slice_centres

WEIR_STYLE = {("none", 1.0): ("k", "o", "no weir"), ("annular", 1.0): ("C0", "s", "annular"),
              ("spiral", 1.0): ("C3", "^", "spiral"), ("spiral", -1.0): ("C1", "v", "spiral, reversed")}


def axial_shares(metrics: dict, zone: str = "axial") -> np.ndarray:
    """Window-mean oil share per axial slice, in slice order (low end first)."""
    keys = sorted(k for k in metrics if k.startswith(f"{zone}_s_") and k[len(zone) + 3:].isdigit())
    return np.array([np.nan if metrics[k] is None else metrics[k] for k in keys], dtype=float)


def ring_radii(metrics: dict, zone: str = "axial") -> np.ndarray:
    """Window-mean ring inner radius per slice (m)."""
    keys = sorted(k for k in metrics if k.startswith(f"{zone}_ri_") and k[len(zone) + 4:].isdigit())
    return np.array([np.nan if metrics[k] is None else metrics[k] for k in keys], dtype=float)


def oil_volume(info: dict) -> float:
    """The oil's volume at rest (m^3) from the exact at-rest profile of the run's level."""
    return float(lub.rest_slice_volumes(info["oil_level_m"], math.radians(info["theta_deg"]), info["radius_m"],
                                        info["length_m"], info["shaft_radius_m"]).sum())


def rest_shares(info: dict, bins: int) -> np.ndarray:
    """Exact oil share per slice at rest for the run's level (plain bore: for runs without a weir)."""
    v = lub.rest_slice_volumes(info["oil_level_m"], math.radians(info["theta_deg"]), info["radius_m"],
                               info["length_m"], info["shaft_radius_m"], bins=bins)
    return v / v.sum()


def ring_theory(info: dict, metrics: dict, bins: int) -> np.ndarray:
    """lubrication.ring_inner_radius at the slices' centres for the run's oil (its window volume ratio)."""
    L = info["length_m"]
    z = slice_centres(L, bins) + 0.5 * L
    volume = oil_volume(info) * (metrics.get("volume_ratio") or 1.0)
    return lub.ring_inner_radius(z, volume, info["radius_m"], L, info["omega_rad_s"], math.radians(info["theta_deg"]),
                                 info["shaft_radius_m"])


def run_table(df: pd.DataFrame, recs: dict) -> pd.DataFrame:
    """One row per run (module docstring)."""
    rows = []
    cost = cpu_rate(df)
    for i, r in df.iterrows():
        rec = recs.get(r["key"]) or {}
        info, m, tm = rec.get("info") or {}, rec.get("metrics") or {}, rec.get("timings") or {}
        cfg = rec.get("config") or {}
        scene = cfg.get("scene") or {}
        sense = info.get("sense", -1.0 if r.get("reverse") is True else 1.0)
        row = {"group": r["group"], "weir": info.get("weir", r.get("weir", scene.get("weir"))), "sense": sense,
               "froude_r": info.get("froude_r", r.get("froude_r")),
               "cos_theta_over_froude_r": info.get("cos_theta_over_froude_r"),
               "fill": info.get("fill", r.get("fill")), "seed": (cfg.get("run") or {}).get("seed", r.get("seed")),
               "status": r["status"],
               "particles": tm.get("particles"), "steps": tm.get("steps"),
               "us_per_particle_step": tm.get("us_per_particle_step"), "run_s": tm.get("run_s"),
               "cpu_s_per_simulated_s": cost[i], "key": r["key"]}
        if r["status"] == "ok" and m:
            start = ((rec.get("profiles") or {}).get("shares") or {}).get("upper_share") or [float("nan")]
            row.update(upper_share_start=start[0], upper_share=m.get("upper_volume_share"),
                       lower_share=m.get("lower_volume_share"),
                       upper_depth_mm=1e3 * (m.get("upper_depth_depth") or float("nan")),
                       coverage=m.get("film_coverage"), volume_ratio=m.get("volume_ratio"))
            shares = axial_shares(m)
            if len(shares) and info.get("oil_level_m") is not None and info.get("weir") == "none":
                rest = rest_shares(info, len(shares))
                row["upper_share_at_rest"] = float(rest[-2:].sum()) if len(rest) == 10 else float("nan")
            if r["group"] == "ring" and len(shares):
                res = ring_radii(m) - ring_theory(info, m, len(shares))
                row.update(ring_rms_over_l0=float(np.sqrt(np.nanmean(res**2))) / info["l0"],
                           ring_rms_over_R=float(np.sqrt(np.nanmean(res**2))) / info["radius_m"],
                           ring_rms_inner_over_l0=float(np.sqrt(np.nanmean(res[1:-1] ** 2))) / info["l0"])
        elif r["status"] == "diverged":
            row["reason"] = rec.get("reason")
        rows.append(row)
    return pd.DataFrame(rows)


def weir_effects(table: pd.DataFrame) -> pd.DataFrame:
    """Per speed: each weir's upper share minus the plain bore's (lattice starts), and the scatter: the largest
    |seeded - unseeded| upper share of the same case over the cases run twice."""
    ok = table[(table["status"] == "ok") & (table["group"] != "ring")]
    rows = []
    for fr, grp in ok.groupby("froude_r"):
        base = grp[(grp["weir"] == "none") & grp["seed"].isna()]
        if base.empty:
            continue
        b = float(base["upper_share"].iloc[0])
        pairs = []
        for (weir, sense), g in grp.groupby(["weir", "sense"]):
            if g["seed"].notna().any() and g["seed"].isna().any():
                pairs.append(abs(float(g[g["seed"].notna()]["upper_share"].iloc[0])
                                 - float(g[g["seed"].isna()]["upper_share"].iloc[0])))
        scatter = max(pairs) if pairs else float("nan")
        for (weir, sense), g in grp[grp["seed"].isna()].groupby(["weir", "sense"]):
            if weir == "none":
                continue
            d = float(g["upper_share"].iloc[0]) - b
            rows.append({"froude_r": fr, "weir": weir, "sense": sense, "upper_share": float(g["upper_share"].iloc[0]),
                         "no_weir_upper_share": b, "difference": d, "scatter": scatter,
                         "exceeds_scatter": bool(abs(d) > scatter) if np.isfinite(scatter) else None})
    return pd.DataFrame(rows)


def spiral_split(effects: pd.DataFrame) -> pd.DataFrame:
    """Per speed, the spiral's effect on the upper share split into its pumping part (forward - reversed) / 2,
    which changes sign with the rotation, and its damming part (forward + reversed) / 2 - no weir, which does not."""
    rows = []
    for fr, g in effects[effects["weir"] == "spiral"].groupby("froude_r"):
        fwd, rev = g[g["sense"] > 0], g[g["sense"] < 0]
        if fwd.empty or rev.empty:
            continue
        f, r = float(fwd["upper_share"].iloc[0]), float(rev["upper_share"].iloc[0])
        base, scatter = float(fwd["no_weir_upper_share"].iloc[0]), float(fwd["scatter"].iloc[0])
        rows.append({"froude_r": fr, "forward": f, "reversed": r, "no_weir": base, "pumping": 0.5 * (f - r),
                     "damming": 0.5 * (f + r) - base, "scatter": scatter})
    return pd.DataFrame(rows)


def _style(weir, sense):
    return WEIR_STYLE.get((weir, float(sense or 1.0)), ("C7", "x", f"{weir} {sense}"))


def _share_figure(table: pd.DataFrame, rep: Path) -> str | None:
    ok = table[(table["status"] == "ok") & (table["group"] != "ring")]
    if ok.empty:
        return None
    fig, axes = new_figure(1, 1, panel=(4.6, 3.4))
    ax = axes[0][0]
    for (weir, sense), g in ok.groupby(["weir", "sense"]):
        c, mk, label = _style(weir, sense)
        main = g[g["seed"].isna()].sort_values("froude_r")
        ax.plot(main["froude_r"], main["upper_share"], mk + "-", color=c, label=label)
        seeded = g[g["seed"].notna()]
        if len(seeded):
            ax.plot(seeded["froude_r"], seeded["upper_share"], mk, color=c, mfc="none", ms=8,
                    label=label + " (jittered start)")
    none_rest = ok["upper_share_at_rest"].dropna() if "upper_share_at_rest" in ok else pd.Series(dtype=float)
    if len(none_rest):  # only plain-bore runs carry it (run_table)
        ax.axhline(float(none_rest.iloc[0]), color="k", ls=":", lw=0.8, label="at rest (exact, no weir)")
    ax.set_xscale("log")
    ax.set_xlabel("Fr_R = omega^2 R / g")
    ax.set_ylabel("oil share in the upper bearing zone")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    return str(save(fig, rep / "upper_share.png").name)


def _per_speed(table: pd.DataFrame, recs: dict, rep: Path, name: str, draw, xlabel: str, ylabel: str) -> str | None:
    """One panel per speed of the weir runs from lattice starts; draw(ax, row, record) plots one run."""
    ok = table[(table["status"] == "ok") & (table["group"] != "ring") & table["seed"].isna()]
    speeds = sorted(ok["froude_r"].unique())
    if not speeds:
        return None
    fig, axes = new_figure(1, len(speeds), panel=(3.8, 3.2))
    for ax, fr in zip(axes[0], speeds):
        for _, row in ok[ok["froude_r"] == fr].sort_values("weir", key=lambda w: w != "none").iterrows():
            draw(ax, row, recs[row["key"]])
        ax.set_title(f"Fr_R {fr:g}", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    return str(save(fig, rep / name).name)


def _draw_profile(ax, row, rec) -> None:
    """Oil share per slice of one run; the exact pool at rest beside the plain bore's."""
    m, info = rec["metrics"], rec["info"]
    s = axial_shares(m)
    z = slice_centres(info["length_m"], len(s)) + 0.5 * info["length_m"]
    c, mk, label = _style(row["weir"], row["sense"])
    ax.plot(z / info["radius_m"], s, mk + "-", color=c, label=label, ms=4)
    if row["weir"] == "none":
        ax.plot(z / info["radius_m"], rest_shares(info, len(s)), "k:", lw=1, label="at rest (exact)")


def _draw_share_series(ax, row, rec) -> None:
    """Upper-zone share against revolutions of one run (the record's shares series)."""
    series = (rec.get("profiles") or {}).get("shares") or {}
    if "upper_share" not in series:
        return
    rev = np.asarray(series["t"]) * rec["info"]["omega_rad_s"] / (2.0 * math.pi)
    c, _, label = _style(row["weir"], row["sense"])
    ax.plot(rev, series["upper_share"], "-", color=c, lw=1, label=label)


def _ring_figure(table: pd.DataFrame, recs: dict, rep: Path) -> str | None:
    ring = table[(table["group"] == "ring") & (table["status"] == "ok")].sort_values("froude_r")
    if ring.empty:
        return None
    fig, axes = new_figure(1, 2, panel=(4.0, 3.2))
    for k, (_, row) in enumerate(ring.iterrows()):
        rec = recs[row["key"]]
        m, info = rec["metrics"], rec["info"]
        ri = ring_radii(m)
        z = slice_centres(info["length_m"], len(ri)) + 0.5 * info["length_m"]
        th = ring_theory(info, m, len(ri))
        c = f"C{k}"
        axes[0][0].plot(z / info["radius_m"], ri / info["radius_m"], "o", color=c, ms=4,
                        label=f"Fr_R {row['froude_r']:g} (MPS)")
        axes[0][0].plot(z / info["radius_m"], th / info["radius_m"], "-", color=c, lw=1)
    axes[0][0].set_xlabel("z / R (up the slope)")
    axes[0][0].set_ylabel("ring inner radius r_i / R")
    axes[0][0].set_title("MPS (points), equipotential ring (lines)", fontsize=9)
    axes[0][0].legend(fontsize=6)
    axes[0][1].loglog(ring["cos_theta_over_froude_r"], ring["ring_rms_over_l0"], "o-", label="all slices")
    axes[0][1].loglog(ring["cos_theta_over_froude_r"], ring["ring_rms_inner_over_l0"], "s--",
                      label="without the end slices")
    axes[0][1].legend(fontsize=6)
    xs = sorted(ring["cos_theta_over_froude_r"])
    axes[0][1].set_xticks(xs, [f"{x:.2g}" for x in xs], minor=False)
    axes[0][1].set_xticks([], minor=True)
    axes[0][1].set_xlabel("cos(theta) / Fr_R")
    axes[0][1].set_ylabel("RMS of r_i against the ring (/ l0)")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
    return str(save(fig, rep / "ring.png").name)


def write_last_states(table: pd.DataFrame, recs: dict, rep: Path) -> list[str]:
    """Per run with a final_fluid profile: VTU + PVD of the last state and a free-surface PNG (io.last_state);
    returns the PNG paths relative to the report folder."""
    from mps_opt.io.last_state import write_last_states as write

    items = []
    for _, row in table[table["status"] == "ok"].iterrows():
        seed = "" if pd.isna(row["seed"]) else f"_seed{int(row['seed'])}"
        stem = (f"{row['group']}_{row['weir']}{'_reversed' if (row['sense'] or 1) < 0 else ''}"
                f"_fr{row['froude_r']:g}{seed}")
        t = (((recs.get(row["key"]) or {}).get("profiles") or {}).get("final_fluid") or {}).get("t", float("nan"))
        items.append((stem, recs.get(row["key"]), f"{row['weir']}, Fr_R {row['froude_r']:g}, t = {t:.2f} s"))
    return write(items, rep / "last_state", rep)


@register_report("bearing3d")
def bearing3d_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """Tables, figures, last states and index.md (module docstring)."""
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    table = run_table(df, recs).sort_values(["group", "weir", "sense", "froude_r"])
    table.to_csv(rep / "bearing3d_table.csv", index=False)
    effects = weir_effects(table)
    effects.to_csv(rep / "weir_effects.csv", index=False)
    split = spiral_split(effects) if len(effects) else pd.DataFrame()
    figs = [f for f in (_share_figure(table, rep),
                        _per_speed(table, recs, rep, "axial_profiles.png", _draw_profile, "z / R (up the slope)",
                                   "oil share per slice"),
                        _per_speed(table, recs, rep, "upper_share_time.png", _draw_share_series, "revolutions",
                                   "upper-zone oil share"),
                        _ring_figure(table, recs, rep)) if f]
    pngs = write_last_states(table, recs, rep)
    shown = table.drop(columns=["key"])
    text = [f"# {camp.name}: oil in the inclined 3D roller", "", camp.description, "", _md_table(shown), "",
            "## Weir against no weir (upper-zone oil share)", "",
            _md_table(effects) if len(effects) else "(no pairs yet)", "",
            "## The spiral: pumping (changes sign with the rotation) and damming (does not)", "",
            _md_table(split) if len(split) else "(needs the forward and the reversed spiral)", ""]
    text += [f"![{f}]({f})" for f in figs]
    text += ["", "## Last states (free surface, coloured by speed; VTU/PVD beside each PNG)", ""]
    text += [f"![{p}]({p})" for p in pngs]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    return {"table": table.replace({np.nan: None}).to_dict(orient="records"),
            "weir_effects": effects.replace({np.nan: None}).to_dict(orient="records"),
            "spiral_split": split.replace({np.nan: None}).to_dict(orient="records"), "figures": figs,
            "last_states": pngs}
