"""Does the PPE tolerance change the still-water answer? Metrics per solver.tolerance, with their run-to-run spread.

    python benchmarks/ppe_tolerance.py [--workers 2] [--dh 0.025 0.015] [--tol 1e-3 3e-4 1e-4 1e-5 1e-6 1e-8]
                                       [--replicas 3] [--out docs/ppe-tolerance.md] [--set solver.name=pcg_ric0]

The runs are chaotic: any change of round-off gives a different but statistically equal trajectory, so
one run per tolerance cannot tell a real change from noise. Each case is repeated `replicas` times with the
Courant number changed by k x 0.1 % (relative): far too little to move a metric systematically, enough to
make an independent realisation. (Scaling gravity instead does not work: with dt ~ 1/sqrt(g) the scaled run
is the same run, and the replicas came out identical.) The table
gives mean and standard deviation per tolerance, and flags (*) a mean that lies more than 2 combined
standard errors from the tightest tolerance's mean. 2D still water, 1.5 s, window t >= 0.5 s; mean PPE
iterations and us per particle-step (one thread per run) alongside."""
from __future__ import annotations

import argparse
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from common import scene_overrides

SOURCES = [("standard MPS (beta = gamma = 1)", {"source.beta": 1.0, "source.gamma": 1.0}),
           ("Kondo-Koshizuka (0.64, 0.15)", {"source.beta": 0.64, "source.gamma": 0.15})]
METRICS = [("max_velocity", "max u/sqrt(gh)", "{:.4f}"), ("gradient_error_pct", "grad. err. %", "{:.3f}"),
           ("compression_ratio", "compression", "{:.4f}"), ("pressure_std_pct", "probe std %", "{:.3f}")]


def one(job):
    label, overrides, dh, tol, k, extra = job
    import numba

    numba.set_num_threads(1)
    from mps_opt.config import resolve
    from mps_opt.run import simulate

    courant = resolve("still_water").run.courant * (1.0 + 1e-3 * k)
    r = simulate(resolve("still_water", {"scene.dh": dh, "solver.tolerance": tol, "run.courant": courant,
                                         "run.end_time": 1.5, **overrides, **extra}, source="kondo_koshizuka"))
    return label, dh, tol, k, r.status, r.metrics, r.timings


def _stats(values):
    m = statistics.fmean(values)
    s = statistics.stdev(values) if len(values) > 1 else 0.0
    return m, s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dh", type=float, nargs="+", default=[0.025, 0.015])
    ap.add_argument("--tol", type=float, nargs="+", default=[1e-3, 3e-4, 1e-4, 1e-5, 1e-6, 1e-8])
    ap.add_argument("--replicas", type=int, default=3)
    ap.add_argument("--out", default=None, help="also write the Markdown table here")
    ap.add_argument("--set", action="append", default=[], help="extra section.key=value for every run")
    args = ap.parse_args(argv)
    extra = scene_overrides(ap, args.set)
    jobs = [(label, o, dh, tol, k, extra) for dh in args.dh for (label, o) in SOURCES for tol in args.tol
            for k in range(args.replicas)]
    results: dict = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for label, dh, tol, k, status, m, t in ex.map(one, jobs):
            results.setdefault((label, dh, tol), []).append((status, m, t))
            print(f"{label} dh={dh:g} tol={tol:g} k={k}: {status} its={t['ppe_iterations_mean']:.1f} "
                  + " ".join(f"{key}={m.get(key, float('nan')):.4g}" for key, _, _ in METRICS), flush=True)
    lines = ["| case | d/h | tolerance | PPE its | us/p-step | " + " | ".join(h for _, h, _ in METRICS) + " |",
             "|---|---|---|---|---|" + "---|" * len(METRICS)]
    for dh in args.dh:
        for label, _ in SOURCES:
            ref_tol = min(args.tol)
            ref = [m for s, m, _ in results[(label, dh, ref_tol)] if s == "ok"]
            for tol in sorted(args.tol, reverse=True):
                runs = results[(label, dh, tol)]
                ok = [m for s, m, _ in runs if s == "ok"]
                its = statistics.fmean(t["ppe_iterations_mean"] for _, _, t in runs)
                us = statistics.median(t["us_per_particle_step"] for _, _, t in runs)
                cells = []
                for key, _, fmt in METRICS:
                    if len(ok) < len(runs):
                        cells.append(f"{len(runs) - len(ok)} diverged")
                        continue
                    m, s = _stats([r[key] for r in ok])
                    rm, rs = _stats([r[key] for r in ref])
                    se = ((s**2 + rs**2) / max(len(ok), 1)) ** 0.5
                    flag = " *" if tol != ref_tol and abs(m - rm) > 2.0 * se else ""
                    cells.append(f"{fmt.format(m)} ± {fmt.format(s)}{flag}")
                lines.append(f"| {label} | {dh:g} | {tol:g} | {its:.1f} | {us:.2f} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
