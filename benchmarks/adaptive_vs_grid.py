"""Adaptive design against the grid: feasible-region IoU, optimum and runs, from finished study directories.

    python benchmarks/adaptive_vs_grid.py GRID_DIR ADAPTIVE_DIR [--floor GRID2_DIR] [--json out.json]

Each directory's stored results table (results.parquet) is re-analysed with this checkout's analysis under the
ADAPTIVE study's filter, score and surfaces (so both regions answer the same question), on the study's evaluation
grid (101 x 101 over the ranges): the region is the intersection over resolutions of the primary policy's feasible
masks. IoU = |A n B| / |A u B|. --floor: a second grid (other seeds); IoU(grid, grid2) is the noise floor the
adaptive design is measured against. The optimum is the study's rule on each analysis; its score is the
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
    return {"dir": str(d), "analysis": a, "mask": np.asarray(pol.intersection, dtype=bool),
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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grid", type=Path)
    p.add_argument("adaptive", type=Path)
    p.add_argument("--floor", type=Path, help="a second grid study directory (other seeds)")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    like = load_study(args.adaptive / "config.toml")
    g, ad = region(args.grid, like), region(args.adaptive, like)
    out = {"iou_adaptive_vs_grid": iou(g["mask"], ad["mask"]),
           "grid": {k: v for k, v in g.items() if k not in ("analysis", "mask")},
           "adaptive": {k: v for k, v in ad.items() if k not in ("analysis", "mask")},
           "feasible_share": {"grid": float(g["mask"].mean()), "adaptive": float(ad["mask"].mean())}}
    out["score_at_optimum_on_grid_surfaces"] = {"grid": score_at(g["analysis"], g["optimum"]),
                                                "adaptive": score_at(g["analysis"], ad["optimum"])}
    if args.floor:
        g2 = region(args.floor, like)
        out["iou_floor_grid_vs_grid"] = iou(g["mask"], g2["mask"])
        out["grid2"] = {k: v for k, v in g2.items() if k not in ("analysis", "mask")}
    text = json.dumps(out, indent=2, default=float)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
