"""Replicated score of candidate optima: the same (beta, gamma) run from several jittered starts.

    python benchmarks/optimum_replicates.py --study paper-adaptive --dh 0.025 \
        --point 0.505,0.271 --point 1.0,0.118 --seeds 10 --out runs/optima [--workers 2] [--json out.json]

Each point runs with run.seed = 1..SEEDS (the study's run config otherwise: its scene, set and resolution), into
a resumable run store in OUT (a killed script reruns only the missing runs). Per point and objective of the
study's filter and score: the mean over seeds and its 95 % Student-t interval, and the share of seeds that meet
each threshold (the point's replicated P(feasible)). Then, for every pair of points, Welch's t-test on the score:
two optima are not distinguishable when the difference of their means is not significant at 5 %
(and its 95 % interval is printed, so a user sees how large a difference the replicates could have shown).
Why: a surface fitted to single runs gives a score at a point; the replicates give that score's scatter, the
yardstick the grid's and the adaptive design's optima are compared with (docs/adaptive.md)."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

from mps_opt import SOLVER_VERSION
from mps_opt.analysis.replicates import summarise
from mps_opt.run import run_record
from mps_opt.runs.driver import run_designs
from mps_opt.runs.pool import study_executor
from mps_opt.runs.results import gather_results
from mps_opt.runs.store import RunStore
from mps_opt.study.criteria import parse_thresholds
from mps_opt.study.definition import StudyError, load_study, run_config


def _point(text: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--point {text!r}: comma-separated numbers") from None
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"--point {text!r}: {n} values (the study's inputs)")
    return values


def _column(df, name: str) -> str:
    """The results table's column of a label or metric (stored flat or under labels./metrics.)."""
    for col in (name, f"labels.{name}", f"metrics.{name}"):
        if col in df:
            return col
    raise KeyError(f"results table has no column {name!r}")


def welch(a: np.ndarray, b: np.ndarray) -> dict:
    """Welch's t-test of mean(a) - mean(b) and the difference's 95 % interval (Welch-Satterthwaite dof)."""
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = float(np.sqrt(va + vb))
    dof = float((va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))) if se > 0 else float("inf")
    diff = float(a.mean() - b.mean())
    half = float(stats.t.ppf(0.975, dof) * se)
    p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    return {"difference": diff, "low": diff - half, "high": diff + half, "p_value": p}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper-adaptive")
    ap.add_argument("--dh", type=float, required=True)
    ap.add_argument("--point", action="append", required=True, help="input values in the study's order")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    try:
        study = load_study(args.study)
    except StudyError as exc:
        ap.error(str(exc))
    if args.seeds < 2:
        ap.error(f"--seeds {args.seeds}: at least 2 (an interval needs two realisations)")
    try:
        points = [_point(p, len(study.axes)) for p in args.point]
        designs = [{"run_config": run_config(study, pt, args.dh, None, seed),
                    "labels": {**dict(zip(study.inputs, pt)), "dh": args.dh, "replicate": seed, "point": i}}
                   for i, pt in enumerate(points) for seed in range(1, args.seeds + 1)]
    except (argparse.ArgumentTypeError, StudyError) as exc:
        ap.error(str(exc))
    store = RunStore(args.out)
    t0 = time.perf_counter()
    dims = tuple(sorted({int(d["run_config"]["scene"]["dim"]) for d in designs}))
    with study_executor("process", args.workers, None, study.scene, dims) as executor:
        counts = run_designs(designs, store, run_record, executor, solver_version=SOLVER_VERSION, progress="lines")
    df = gather_results(designs, store, SOLVER_VERSION)
    score = study.select.score
    thresholds = {t.objective: t for t in parse_thresholds(study.filter)}
    objectives = list(dict.fromkeys([score, *thresholds]))
    out = {"study": study.name, "dh": args.dh, "seeds": args.seeds, "score": score, "points": [],
           "runs": counts, "wall_s": time.perf_counter() - t0,
           "run_time_s": float(df["timings.run_s"].sum()) if "timings.run_s" in df else None}
    print(f"\n{study.name} at resolution {args.dh}, seeds 1..{args.seeds}; 95 % t-intervals of the mean")
    scores = []
    for i, pt in enumerate(points):
        rows = df[df[_column(df, "point")] == i]
        ok = rows["status"] == "ok"
        entry = {"point": dict(zip(study.inputs, pt)), "ok": int(ok.sum()), "diverged": int((rows["status"] == "diverged").sum())}
        for name in objectives:
            x = rows.loc[ok, _column(df, name)].to_numpy(float)
            est = summarise(x)  # mean and its 95 % Student-t interval (nan bounds below 2 values)
            entry[name] = {"mean": est.mean, "low": est.lo, "high": est.hi, "values": x.tolist()}
            if name in thresholds:
                entry[name]["share_meeting"] = float(np.mean(thresholds[name].satisfied(x))) if len(x) else 0.0
        scores.append(rows.loc[ok, _column(df, score)].to_numpy(float))
        out["points"].append(entry)
        text = ", ".join(f"{k} {v['mean']:.4g} [{v['low']:.4g}, {v['high']:.4g}]"
                         + (f" (meets {100 * v['share_meeting']:.0f} %)" if "share_meeting" in v else "")
                         for k, v in entry.items() if isinstance(v, dict) and "mean" in v)
        print(f"  {entry['point']}: {entry['ok']} ok, {entry['diverged']} diverged; {text}")
    out["pairs"] = []
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            w = {"a": i, "b": j, **welch(scores[i], scores[j])}
            out["pairs"].append(w)
            same = "not distinguishable at 5 %" if w["p_value"] >= 0.05 else "different at 5 %"
            print(f"  {score}: point {i} - point {j} = {w['difference']:.4g} [{w['low']:.4g}, {w['high']:.4g}], "
                  f"Welch p = {w['p_value']:.3f}: {same}")
    print(f"  {len(designs)} runs ({counts.get('runs_computed', 0)} computed), run time "
          f"{(out['run_time_s'] or 0) / 60:.1f} min, wall {out['wall_s'] / 60:.1f} min")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
