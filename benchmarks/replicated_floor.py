"""Noise floor of a feasible region against the number of replicates per grid point.

    python benchmarks/replicated_floor.py GRID_DIR... --like ADAPTIVE_DIR [--splits 3] [--json out.json] [--figure out.png]

GRID_DIR...: finished studies of the same grid, each with its own seed (run.seed). For k = 1 .. n/2 replicates the
directories are split into two disjoint sets of k (up to --splits splits per k, spread over every possible one);
each side's runs are pooled into one results table (k runs per grid point) and analysed with this checkout's
analysis under the --like study's filter, score and surfaces (benchmarks/adaptive_vs_grid.py). The Kriging surfaces
carry a fitted noise term (WhiteKernel), so their mean over k replicates is the k-run average the feasible region is
read from. IoU(side A, side B) on the 101 x 101 evaluation grid is the floor at k replicates: the agreement two
independent k-replicate grids reach. Also per side: the surfaces' Q^2, the feasible share and the optimum; and over
all the grids, the share of each objective's variance the inputs explain against the seed (variance_shares)."""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).parent))
from adaptive_vs_grid import _study_for, iou  # noqa: E402

from mps_opt.analysis.study_analysis import analyse  # noqa: E402
from mps_opt.study.definition import load_study  # noqa: E402


def splits(n: int, k: int, limit: int) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Up to `limit` pairs (A, B) of disjoint k-subsets of range(n), A before B, evenly spread over all of them."""
    pairs = [(a, b) for a in itertools.combinations(range(n), k) for b in itertools.combinations(range(n), k)
             if not set(a) & set(b) and a < b]
    if len(pairs) <= limit:
        return pairs
    return [pairs[i] for i in np.linspace(0, len(pairs) - 1, limit).round().astype(int)]


def pooled(dirs: list[Path], like) -> dict:
    """The analysis of the runs of `dirs` pooled into one table (k runs per grid point)."""
    study = _study_for(dirs[0], like)
    df = pd.concat([pd.read_parquet(d / "results.parquet") for d in dirs], ignore_index=True)
    a = analyse(df, study)
    pol = a.policies[a.primary]
    diag = a.diagnostics
    q2 = {} if diag is None or not len(diag) else {
        r: dict(zip(g["objective"], (float(v) for v in g["q2"]))) for r, g in diag[diag["policy"] == a.primary].groupby("resolution")}
    return {"mask": np.asarray(pol.intersection, dtype=bool),
            "masks": {r: np.asarray(m, dtype=bool) for r, m in pol.masks.items()}, "q2": q2,
            "optimum": {k: v for k, v in dict(pol.optimum).items() if k != "rule"}, "runs": len(df)}


def variance_shares(dirs: list[Path], objectives: dict) -> dict:
    """Two-way random-effects split of each objective (latent scale: log where its surface is log) over grids of
    the same points with different seeds: the share of variance the point (the inputs) explains, the seed's common
    offset, and the seed x point rest (ANOVA mean squares, Montgomery 2017 ch. 13). Points every grid ran."""
    tables = [pd.read_parquet(d / "results.parquet") for d in dirs]
    keys = ["beta", "gamma", "dh"]
    common = set.intersection(*(set(map(tuple, t[keys].to_numpy())) for t in tables))
    out = {}
    for name, spec in objectives.items():
        cols = []
        for t in tables:
            t = t[t[keys].apply(tuple, axis=1).isin(common)].sort_values(keys)
            v = t[name].to_numpy(float)
            cols.append(np.log(v) if spec.log else v)
        y = np.column_stack(cols)
        if not np.isfinite(y).all():
            continue
        n, k = y.shape
        grand, point, seed = y.mean(), y.mean(1, keepdims=True), y.mean(0, keepdims=True)
        ms_point = k * ((point - grand) ** 2).sum() / (n - 1)
        ms_seed = n * ((seed - grand) ** 2).sum() / (k - 1)
        ms_rest = ((y - point - seed + grand) ** 2).sum() / ((n - 1) * (k - 1))
        parts = {"point": max((ms_point - ms_rest) / k, 0.0), "seed_offset": max((ms_seed - ms_rest) / n, 0.0),
                 "seed_x_point": ms_rest}
        total = sum(parts.values())
        out[name] = {p: v / total for p, v in parts.items()} | {"points": n, "grids": k}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grids", type=Path, nargs="+")
    p.add_argument("--like", type=Path, required=True, help="study directory whose filter/score/surfaces to use")
    p.add_argument("--splits", type=int, default=3, help="splits per replicate count (default 3)")
    p.add_argument("--json", type=Path)
    p.add_argument("--figure", type=Path)
    args = p.parse_args(argv)
    n = len(args.grids)
    if n < 2:
        p.error(f"grids: at least 2 study directories, got {n}")
    if args.splits < 1:
        p.error(f"--splits = {args.splits}: allowed 1 or more")
    like = load_study(args.like / "config.toml")
    cache: dict[tuple[int, ...], dict] = {}

    def side(ix):
        if ix not in cache:
            cache[ix] = pooled([args.grids[i] for i in ix], like)
        return cache[ix]

    out = {"grids": [str(g) for g in args.grids], "like": str(args.like), "by_replicates": {}}
    for k in range(1, n // 2 + 1):
        rows = []
        for a_ix, b_ix in splits(n, k, args.splits):
            a, b = side(a_ix), side(b_ix)
            rows.append({"a": [args.grids[i].name for i in a_ix], "b": [args.grids[i].name for i in b_ix],
                         "iou": iou(a["mask"], b["mask"]),
                         "iou_by_resolution": {r: iou(m, b["masks"][r]) for r, m in a["masks"].items() if r in b["masks"]},
                         "feasible_share": [float(a["mask"].mean()), float(b["mask"].mean())],
                         "q2": [a["q2"], b["q2"]], "optimum": [a["optimum"], b["optimum"]]})
            print(f"k={k} {rows[-1]['a']} vs {rows[-1]['b']}: IoU {rows[-1]['iou']:.3f}", flush=True)
        v = np.array([r["iou"] for r in rows])
        out["by_replicates"][str(k)] = {"splits": rows, "iou_median": float(np.median(v)),
                                        "iou_min": float(v.min()), "iou_max": float(v.max())}
    out["variance_shares"] = variance_shares(args.grids, like.surrogate.objectives)
    for name, v in out["variance_shares"].items():
        print(f"{name}: point {v['point']:.2f}, seed offset {v['seed_offset']:.2f}, seed x point {v['seed_x_point']:.2f}")
    text = json.dumps(out, indent=2, default=float)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    if args.figure:
        from mps_opt.report.style import new_figure, save

        fig, axes = new_figure(1, 1, panel=(4.2, 3.2))
        ax = axes[0, 0]
        for k, d in out["by_replicates"].items():
            vals = [r["iou"] for r in d["splits"]]
            ax.plot([int(k)] * len(vals), vals, "o", color="tab:blue", mfc="none")
            ax.plot(int(k), d["iou_median"], "_", color="k", ms=16, mew=2)
        ax.set_xlabel("replicates per grid point (each side)")
        ax.set_ylabel("IoU, two grids' regions")
        ax.set_xticks([int(k) for k in out["by_replicates"]])
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        save(fig, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
