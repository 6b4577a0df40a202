"""The adaptive stop rule's uncertain share on a finished study, run level against mean surface, per prefix.

    python benchmarks/stop_share.py STUDY_DIR [--start 18] [--step 2] [--json out.json]

For the first n design points of STUDY_DIR's stored results (results.parquet, in run order; n = start, start +
step, ..., all), the study's surfaces are fitted as the adaptive design fits them (mps_opt.analysis.adaptive) and
the share of the select grid with 0.05 < P(feasible) < 0.95 is printed twice: with P of a new run meeting the
thresholds (the fitted white noise in sigma) and with P of the mean surfaces meeting them (noise left out: what the
stop rule reads). Also the expected IoU of the mean-feasible region (P >= 0.5) with the truth under each P,
sum_A P / (|A| + sum_notA P). Works on grid studies too (their points in grid order)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mps_opt.analysis import adaptive
from mps_opt.analysis.select import p_feasible
from mps_opt.study.definition import load_study
from mps_opt.sweep.adaptive_run import criteria_of, resolution_labels


def observations(study, df: pd.DataFrame, criteria) -> list:
    """One adaptive.Observation per stored run (row order), resolutions labelled as the study labels them."""
    labels = dict(zip(sorted(study.dh, reverse=True), resolution_labels(study)))
    return [adaptive.Observation(tuple(float(r[n]) for n in study.inputs), labels[float(r["dh"])], str(r["status"]),
                                 {m: float(r[m]) for m in criteria.fitted if m in r.index})
            for _, r in df.iterrows()]


def shares(study, criteria, observed) -> dict:
    """Run-level and mean-surface uncertain share and expected IoU of one fit."""
    fit = adaptive._fit(study.axes, criteria, adaptive._table(observed, criteria.resolutions))
    grid = adaptive._grid(study.axes, criteria.grid)
    lo, hi = adaptive.UNCERTAIN_BAND
    out = {}
    for name, noise in (("run", True), ("mean", False)):
        joint = np.prod(np.stack([p_feasible(fit.surfaces[r], criteria.thresholds, grid, p_stable=fit.stability[r],
                                             noise=noise) for r in criteria.resolutions]), axis=0)
        inside = joint >= 0.5
        out[f"share_{name}"] = float(np.mean((joint > lo) & (joint < hi)))
        out[f"expected_iou_{name}"] = float(joint[inside].sum() / (inside.sum() + joint[~inside].sum()))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study_dir", type=Path)
    p.add_argument("--start", type=int, default=18)
    p.add_argument("--step", type=int, default=2)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    if args.start < 3 or args.step < 1:
        p.error(f"--start {args.start} / --step {args.step}: allowed start >= 3, step >= 1")
    study = load_study(args.study_dir / "config.toml")
    criteria = criteria_of(study)
    observed = observations(study, pd.read_parquet(args.study_dir / "results.parquet"), criteria)
    n_points = len(dict.fromkeys(o.point for o in observed))
    rows = []
    for n in sorted(set(range(min(args.start, n_points), n_points + 1, args.step)) | {n_points}):
        rows.append({"points": n, **shares(study, criteria, adaptive._prefix(observed, n))})
        r = rows[-1]
        print(f"{n:4d} points: uncertain share run {r['share_run']:.3f} mean {r['share_mean']:.3f}; expected IoU "
              f"run {r['expected_iou_run']:.3f} mean {r['expected_iou_mean']:.3f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps({"study_dir": str(args.study_dir), "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
