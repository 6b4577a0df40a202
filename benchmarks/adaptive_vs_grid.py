"""Adaptive design against the grid: feasible-region IoU, optimum and runs, from finished study directories.

    python benchmarks/adaptive_vs_grid.py GRID_DIR ADAPTIVE_DIR [--floor GRID2_DIR] [--json out.json] [--figure out.png]

Each directory's stored results table (results.parquet) is re-analysed with this checkout's analysis under the
ADAPTIVE study's filter, score and surfaces (so both regions answer the same question), on the study's evaluation
grid (101 x 101 over the ranges): the region is the intersection over resolutions of the primary policy's feasible
masks. IoU = |A n B| / |A u B|, for the intersection and for every resolution on its own. --floor: a second grid
(other seeds); IoU(grid, grid2) is the noise floor the adaptive design is measured against, at every resolution the
two grids share (and for the intersection when they share all). The optimum's score is also read off the second
grid's surfaces (a second realisation of the same kernel), so each optimum has two scores. The optimum is the study's rule on each analysis; its score is the
surfaces' mean over resolutions at that point, from each analysis' own surfaces and from the grid's (the common
yardstick). Runs and wall time are read from each directory's records and summary."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mps_opt.analysis.study_analysis import analyse
from mps_opt.study.definition import load_study


def _study_for(d: Path, like):
    """The directory's study with `like`'s filter, select and surrogate settings (same question for both)."""
    import dataclasses

    s = load_study(d / "config.toml")
    return dataclasses.replace(s, filter=like.filter, select=like.select, surrogate=like.surrogate)


def region(d: Path, like) -> dict:
    """Feasible intersection, optimum and the analysis of one study directory."""
    study = _study_for(d, like)
    df = pd.read_parquet(d / "results.parquet")
    a = analyse(df, study)
    pol = a.policies[a.primary]
    summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else {}
    run_s = float(df["timings.run_s"].sum()) if "timings.run_s" in df else float("nan")
    diag = a.diagnostics
    q2 = {} if diag is None or not len(diag) else {
        r: dict(zip(g["objective"], g["q2"])) for r, g in diag[diag["policy"] == a.primary].groupby("resolution")}
    return {"dir": str(d), "analysis": a, "mask": np.asarray(pol.intersection, dtype=bool),
            "masks": {r: np.asarray(m, dtype=bool) for r, m in pol.masks.items()}, "q2": q2,
            "optimum": dict(pol.optimum), "runs": int(df["status"].isin(("ok", "diverged")).sum()),
            "points": int(df.groupby("dh").size().max()) if "dh" in df else len(df),
            "run_time_s": run_s, "surface_q2": summary.get("surface_q2"), "stop": (summary.get("adaptive") or {}).get("stop_reason")}


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


def score_at(analysis, point: dict) -> float:
    """Mean over resolutions of the score surface's prediction (objective units) at `point` (beta, gamma)."""
    study = analysis.study
    score = study.select.score
    pol = analysis.policies[analysis.primary]
    names = [k for k in point if k not in ("feasible", "p_feasible", "margin_grid", "rule")]
    x = np.array([[point[k] for k in names]], dtype=float)
    vals = []
    for res, surfaces in pol.surfaces.items():
        s = surfaces.get(score)
        if s is not None:
            vals.append(float(s.predict(x)[0][0]))  # median in objective units (log surfaces: exp(mu))
    return float(np.mean(vals)) if vals else float("nan")


def figure(g: dict, ad: dict, g2: dict | None, like, path: Path) -> None:
    """The grid's feasible region (shaded), its boundary and the second grid's and the adaptive design's, the
    adaptive design's points (initial design and batches) and the optima (2 inputs)."""
    from matplotlib.lines import Line2D

    from mps_opt.analysis.study_analysis import make_grid
    from mps_opt.report.style import label_axes, new_figure, save

    a = ad["analysis"]
    X, Y = make_grid(a.study)
    names = a.study.inputs
    fig, axes = new_figure(1, 1, panel=(5.2, 4.4))
    ax = axes[0, 0]
    ax.contourf(X, Y, g["mask"].astype(float), levels=[0.5, 1.5], colors=["0.85"])
    handles = [Line2D([], [], color="0.85", lw=8, label="grid: feasible (at every d/h it ran)")]
    for d, colour, label in ((g, "k", "grid"), (g2, "0.45", "second grid (other seed)"), (ad, "tab:red", "adaptive")):
        if d is None:
            continue
        m = d["mask"] if label != "second grid (other seed)" or len(d["masks"]) == len(g["masks"]) else \
            np.logical_and.reduce([d["masks"][r] for r in d["masks"]])
        if m.any() and not m.all():
            ax.contour(X, Y, m.astype(float), levels=[0.5], colors=[colour], linewidths=1.4,
                       linestyles="--" if d is g2 else "-")
        handles.append(Line2D([], [], color=colour, ls="--" if d is g2 else "-",
                              label=f"{label} boundary" + (" (its d/h)" if d is g2 else "")))
    df = a.results
    pts = df.drop_duplicates(subset=list(names))
    n0 = len(a.study.points) if a.study.adaptive is None else None
    summary = json.loads((Path(ad["dir"]) / "summary.json").read_text()) if (Path(ad["dir"]) / "summary.json").is_file() else {}
    initial = {tuple(round(float(p[n] if isinstance(p, dict) else p[i]), 6) for i, n in enumerate(names))
               for p in (summary.get("adaptive") or {}).get("initial_points", [])}
    for _, r in pts.iterrows():
        first = tuple(round(float(r[n]), 6) for n in names) in initial if n0 is None else True
        ax.plot(r[names[0]], r[names[1]], marker="o" if first else "s", ms=4, ls="none",
                mfc="white" if first else "tab:red", mec="tab:red")
    handles += [Line2D([], [], marker="o", mfc="white", mec="tab:red", ls="none", label="adaptive: initial points"),
                Line2D([], [], marker="s", mfc="tab:red", mec="tab:red", ls="none", label="adaptive: batches")]
    for d, colour, mk, label in ((g, "k", "*", "grid optimum"), (ad, "tab:red", "*", "adaptive optimum")):
        o = d["optimum"]
        ax.plot(o[names[0]], o[names[1]], marker=mk, color=colour, ms=13, ls="none", mec="white")
        handles.append(Line2D([], [], marker=mk, color=colour, ls="none", ms=11, label=label))
    label_axes(ax, "adaptive design against the 11 x 11 grid", axes=a.study.axes)
    ax.legend(handles=handles, fontsize=6.5, loc="upper left", framealpha=0.85)
    save(fig, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grid", type=Path)
    p.add_argument("adaptive", type=Path)
    p.add_argument("--floor", type=Path, help="a second grid study directory (other seeds)")
    p.add_argument("--json", type=Path)
    p.add_argument("--figure", type=Path, help="PNG: the adaptive design's points over the grid's feasible region")
    args = p.parse_args(argv)
    like = load_study(args.adaptive / "config.toml")
    g, ad = region(args.grid, like), region(args.adaptive, like)
    hide = ("analysis", "mask", "masks")
    out = {"iou_adaptive_vs_grid": iou(g["mask"], ad["mask"]),
           "iou_adaptive_vs_grid_by_resolution": {r: iou(m, ad["masks"][r]) for r, m in g["masks"].items()
                                                  if r in ad["masks"]},
           "grid": {k: v for k, v in g.items() if k not in hide},
           "adaptive": {k: v for k, v in ad.items() if k not in hide},
           "feasible_share": {"grid": float(g["mask"].mean()), "adaptive": float(ad["mask"].mean()),
                              "grid_by_resolution": {r: float(m.mean()) for r, m in g["masks"].items()},
                              "adaptive_by_resolution": {r: float(m.mean()) for r, m in ad["masks"].items()}}}
    out["score_at_optimum_on_grid_surfaces"] = {"grid": score_at(g["analysis"], g["optimum"]),
                                                "adaptive": score_at(g["analysis"], ad["optimum"])}
    g2 = None
    if args.floor:
        g2 = region(args.floor, like)
        shared = [r for r in g["masks"] if r in g2["masks"]]
        out["iou_floor_grid_vs_grid_by_resolution"] = {r: iou(g["masks"][r], g2["masks"][r]) for r in shared}
        if set(shared) == set(g["masks"]):
            out["iou_floor_grid_vs_grid"] = iou(g["mask"], g2["mask"])
        out["grid2"] = {k: v for k, v in g2.items() if k not in hide}
        out["score_at_optimum_on_grid2_surfaces"] = {"grid": score_at(g2["analysis"], g["optimum"]),
                                                     "adaptive": score_at(g2["analysis"], ad["optimum"])}

    text = json.dumps(out, indent=2, default=float)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    if args.figure:
        figure(g, ad, g2, like, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
