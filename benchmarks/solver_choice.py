"""Which 3D PPE solver is faster on each shipped 3D scene: Jacobi-PCG (the `auto` choice) against IC(0)-PCG.

    python benchmarks/solver_choice.py [--threads 1 2] [--steps 0 10 40] [--repeats 3] [--busy]

For each scene (kernel defaults; the scene's own 3D defaults unless named below) the run is advanced with the
default solver and, at each probe step, the same step is solved again with each solver at its calibrated
tolerance (kernel.solver_choice): PPE iterations and the median of `repeats` solve times (ms). `--busy` keeps a
second process spinning on one core meanwhile, as a second study worker or any other job does on a 2-core
machine: a parallel product then waits for the thread that shares its core, so two threads on a busy machine
measure contention, not the solver."""
from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
from dataclasses import replace

import numba
import numpy as np

CASES = {
    "still_water d/h 0.05": ("still_water", {"scene.dim": 3, "scene.dh": 0.05}),
    "rotating_cylinder d/D 0.06 Fr 3": ("rotating_cylinder", {"scene.dim": 3, "scene.dD": 0.06, "scene.froude": 3.0}),
    "roller_bearing R/12 spiral Fr_R 3": ("roller_bearing", {"scene.dim": 3, "scene.dh": 1 / 12, "scene.weir": "spiral",
                                                          "scene.froude_r": 3.0}),
    "roller_bearing R/16 plain": ("roller_bearing", {"scene.dim": 3}),
}
SOLVERS = ("pcg_jacobi", "pcg_ic0")


def _spin(stop):
    while not stop.is_set():
        pass


def probe(scene_name: str, overrides: dict, steps: list[int], repeats: int) -> list[dict]:
    """Per probe step: unknowns and, per solver, iterations and median solve time (ms)."""
    from mps_opt.config import resolve
    from mps_opt.kernel.solver_choice import CALIBRATED_TOLERANCE
    from mps_opt.kernel.timestep import advance, initial_state
    from mps_opt.run import _time_step, _warmup, kernel_setup
    from mps_opt.scenes import SCENES

    cfg = resolve(scene_name, overrides)
    scene = SCENES[cfg.scene_name].build(cfg)
    dim = scene.pos.shape[1]
    _warmup(cfg, dim)
    base = kernel_setup(cfg, scene.l0, dim, scene.nu, gravity=scene.gravity)
    setups = {s: replace(base, solver=s, tolerance=CALIBRATED_TOLERANCE[s]) for s in SOLVERS}
    state = initial_state(scene.pos, scene.vel, scene.ptype, base, scene.p0)
    rows, umax = [], 0.0
    for k in range(max(steps) + 1):
        dt = _time_step(cfg, scene.l0, scene.u_ref, umax, scene.nu)
        accel = scene.body_force(state.t, state.pos, state.vel, dt) if scene.body_force is not None else None
        if k in steps:
            row = {"step": k, "particles": len(scene.pos)}
            for s, su in setups.items():
                times = []
                for _ in range(repeats):
                    _, info = advance(state, su, dt, accel, scene.walls)
                    times.append(info.stage_s["ppe_solve"] * 1e3)
                row["unknowns"] = info.unknowns
                row[f"{s}_its"] = info.ppe_iterations
                row[f"{s}_ms"] = statistics.median(times)
            rows.append(row)
        state, _ = advance(state, base, dt, accel, scene.walls)
        fluid = state.ptype == 0
        umax = float(np.sqrt((state.vel[fluid] ** 2).sum(axis=1)).max())
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, nargs="+", default=[0, 10, 40])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--busy", action="store_true", help="keep one other core busy meanwhile")
    ap.add_argument("--case", nargs="+", default=list(CASES), choices=list(CASES))
    args = ap.parse_args(argv)
    if min(args.threads) < 1 or args.repeats < 1 or min(args.steps) < 0:
        ap.error("--threads and --repeats must be >= 1, --steps >= 0")
    stop = mp.Event()
    spinner = mp.Process(target=_spin, args=(stop,), daemon=True) if args.busy else None
    if spinner:
        spinner.start()
    try:
        print(f"| case | threads | particles | unknowns | Jacobi its | Jacobi ms | IC(0) its | IC(0) ms | IC(0)/Jacobi time |"
              f"{' (one core busy)' if args.busy else ''}")
        print("|---|---|---|---|---|---|---|---|---|")
        for name in args.case:
            for threads in args.threads:
                numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
                rows = probe(*CASES[name], args.steps, args.repeats)
                med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
                print(f"| {name} | {threads} | {med['particles']:.0f} | {med['unknowns']:.0f} | "
                      f"{med['pcg_jacobi_its']:.0f} | {med['pcg_jacobi_ms']:.0f} | {med['pcg_ic0_its']:.0f} | "
                      f"{med['pcg_ic0_ms']:.0f} | {med['pcg_ic0_ms'] / med['pcg_jacobi_ms']:.2f} |", flush=True)
    finally:
        if spinner:
            stop.set()
            spinner.join()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
