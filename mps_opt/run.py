"""One simulation: `simulate(config) -> RunResult`, and the CLI `python -m mps_opt.run SCENE ...`.

The loop: build the scene, warm up (JIT-compile) the kernel on a tiny tank, then step until the end time,
sampling metrics and checking for divergence after every step. A diverging run is a result (status
`diverged` with step, time and reason), never an exception."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import SOLVER_VERSION, __version__
from .config import SCHEMA_VERSION, Config, ConfigError, resolve
from .methods import METHODS
from .io.output_paths import check_json_path, check_out_dir, os_reason
from .scenes.base import StepSeries

RECORD_SCHEMA = 1


@dataclass
class RunResult:
    """Outcome of one run: status ok | diverged | failed, metrics, time series and timings."""

    status: str
    reason: str
    config: Config
    metrics: dict
    timings: dict
    timeseries: dict = field(default_factory=dict)
    diverged_at: dict | None = None
    info: dict = field(default_factory=dict)
    profiles: dict = field(default_factory=dict)

    def to_record(self) -> dict:
        """The JSON record (schema RECORD_SCHEMA): status, reason, resolved config, metrics, timings."""
        return {"schema": RECORD_SCHEMA, "config_schema": SCHEMA_VERSION, "mps_opt": __version__,
                "solver_version": SOLVER_VERSION, "method": self.config.method_name, "seed": self.config.run.seed,
                "status": self.status, "reason": self.reason,
                "diverged_at": self.diverged_at, "config": self.config.to_dict(), "metrics": _clean(self.metrics),
                "timings": _clean(self.timings), "info": _clean(self.info), "profiles": _clean(self.profiles)}


def _clean(d):
    """JSON-safe copy: NaN/inf become None (JSON has no NaN), numpy scalars become floats."""
    if isinstance(d, dict):
        return {k: _clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_clean(v) for v in d]
    if isinstance(d, (np.floating, float)):
        return float(d) if math.isfinite(d) else None
    if isinstance(d, np.integer):
        return int(d)
    return d


def kernel_setup(cfg: Config, l0: float, dim: int, nu: float | None = None, gravity=None, period=()):
    """KernelSetup (resolved numerical constants) for a config and particle spacing l0 (m); nu (m^2/s)
    replaces fluid.nu when a scene imposes it, gravity (m/s^2, dim components) the default vector
    fluid.gravity along -z, and period (m per axis, 0 = not periodic) makes the kernel's box periodic."""
    from .kernel.solvers import USES_AGGREGATES
    from .kernel.timestep import KernelSetup

    k, f, s = cfg.kernel, cfg.fluid, cfg.solver
    if gravity is None:
        gravity = np.zeros(dim)
        gravity[-1] = -f.gravity
    return KernelSetup.from_lattice(
        dim, l0, k.re_number_density, k.re_gradient, k.re_laplacian, rho=f.rho, nu=f.nu if nu is None else nu,
        gravity=gravity,
        surface_threshold=k.surface_threshold, surface_asymmetry=k.surface_asymmetry,
        collision_distance=k.collision_distance * l0, restitution=k.restitution, shifting=k.shifting,
        shifting_cap=k.shifting_cap, source=cfg.source, solver=s.name, tolerance=s.tolerance,
        max_iterations=s.max_iterations, unanchored_boost=s.unanchored_boost, skin=k.skin * l0,
        aggregate_size=s.aggregate_size * l0 if s.name in USES_AGGREGATES else 0.0, max_aggregates=s.max_aggregates,
        gradient_correction=k.gradient_correction, consistent_ppe=k.consistent_ppe,
        near_surface_tension=k.near_surface_tension, surface_correction=k.surface_correction,
        pressure_gradient=k.pressure_gradient, implicit_viscosity=_implicit_viscosity(f, f.nu if nu is None else nu),
        period=tuple(float(x) for x in period))


def _implicit_viscosity(f, nu: float):
    """kernel.viscosity.ImplicitViscosity of fluid section f with viscosity nu (m^2/s), or None (explicit)."""
    if f.viscosity_scheme != "implicit":
        return None
    from .kernel.rheology import RheologyParams
    from .kernel.viscosity import ImplicitViscosity

    rheology = RheologyParams(name=f.rheology, rho=f.rho, nu=nu, yield_stress=f.yield_stress,
                              regularisation=f.regularisation, consistency=f.consistency, flow_index=f.flow_index,
                              shear_rate_floor=f.shear_rate_floor)
    return ImplicitViscosity(rheology=rheology, tolerance=f.viscous_tolerance,
                             max_iterations=f.viscous_max_iterations, preconditioner=f.viscous_preconditioner)


def _warmup(cfg: Config, dim: int) -> float:
    """JIT-compile (or load from the numba cache) every kernel function on a tiny tank; returns seconds."""
    from .kernel.health import fluid_health
    from .kernel.timestep import advance, initial_state
    from .scenes.geometry import box_tank, wall_layers

    t0 = time.perf_counter()
    k = cfg.kernel
    n_wall, n_dummy = wall_layers(k.re_number_density, k.re_gradient, k.re_laplacian)
    inner = (6,) if dim == 2 else (4, 4)
    pos, ptype = box_tank(dim, 0.01, inner, 8, inner + (5,), n_wall, n_dummy)
    setup = kernel_setup(cfg, 0.01, dim)
    st = initial_state(pos, np.zeros_like(pos), ptype, setup)
    for _ in range(2):
        st, _ = advance(st, setup, 1e-4)
    fluid_health(st.pos, st.vel, st.p, st.ptype, pos.min(axis=0), pos.max(axis=0))
    return time.perf_counter() - t0


def _time_step(cfg: Config, l0: float, u_ref: float, umax: float, nu: float | None = None) -> float:
    """Courant rule dt = C l0 / max(|u|max, U_ref), capped by the viscous limit (explicit viscosity only: the
    implicit step has none); or the fixed run.dt."""
    if cfg.run.dt is not None:
        return cfg.run.dt
    dt = cfg.run.courant * l0 / max(umax, u_ref)
    nu = cfg.fluid.nu if nu is None else nu
    if nu > 0 and cfg.fluid.viscosity_scheme == "explicit":
        dt = min(dt, cfg.run.viscous_number * l0 * l0 / nu)
    return dt


def _check(info, cfg: Config, scene, umax: float, finite: bool, lost: int, n_fluid: int,
           tolerance: float) -> str | None:
    """Reason the run has diverged, or None (umax, finite from kernel.health.fluid_health; lost = fluid particles
    that went through a wall or the floor so far, kernel.escape, out of n_fluid)."""
    if not finite or not math.isfinite(umax):
        return "non-finite velocity or pressure"
    if umax > cfg.run.max_speed_factor * scene.u_ref:
        return f"speed {umax:.3g} m/s above {cfg.run.max_speed_factor:g} x U_ref = {cfg.run.max_speed_factor * scene.u_ref:.3g} m/s"
    if lost > cfg.run.max_lost_fraction * n_fluid:
        return (f"{lost} of {n_fluid} fluid particles ({100.0 * lost / n_fluid:.2f} %) left through a wall or the "
                f"floor; allowed <= run.max_lost_fraction = {cfg.run.max_lost_fraction:g}")
    if not info.viscous_converged:
        return (f"implicit viscous solve not converged within fluid.viscous_max_iterations = "
                f"{cfg.fluid.viscous_max_iterations} ({info.viscous_iterations} iterations over the components)")
    if not info.ppe_converged:
        return (f"PPE not converged: relative residual {info.ppe_residual:.2e} after {info.ppe_iterations} "
                f"iterations (solver.tolerance {tolerance:g})")
    return None


def simulate(cfg: Config, out_dir: str | os.PathLike | None = None) -> RunResult:
    """Run one simulation; with out_dir also write config.toml, record.json, timeseries.csv and VTU+PVD."""
    import numba

    from .io.rundir import RunWriter
    from .kernel.escape import Container, park_escaped
    from .kernel.health import fluid_health
    from .kernel.particles import FLUID, jittered_fluid
    from .kernel.timestep import STAGES, advance, initial_state
    from .scenes import SCENES

    numba.set_num_threads(min(cfg.run.threads, numba.config.NUMBA_NUM_THREADS))
    wall0 = time.perf_counter()
    scene = SCENES[cfg.scene_name].build(cfg)
    if cfg.run.seed is not None:
        scene.pos = jittered_fluid(scene.pos, scene.ptype, cfg.run.jitter * scene.l0, cfg.run.seed)
    dim = scene.pos.shape[1]
    compile_s = _warmup(cfg, dim)
    setup = kernel_setup(cfg, scene.l0, dim, scene.nu, gravity=scene.gravity, period=scene.period)
    writer = RunWriter(out_dir, cfg, scene) if out_dir is not None else None

    t_run = time.perf_counter()
    cpu_run = time.process_time()  # this process's CPU time, all its threads: what machine load does not inflate
    swirl0 = np.zeros(scene.pos.shape[0]) if scene.swirl is not None else None
    state = initial_state(scene.pos, scene.vel, scene.ptype, setup, scene.p0, swirl=swirl0)
    fluid = scene.ptype == FLUID
    box_lo = np.broadcast_to(np.asarray(scene.bbox_lo, dtype=np.float64), (dim,)).copy()
    box_hi = np.broadcast_to(np.asarray(scene.bbox_hi, dtype=np.float64), (dim,)).copy()
    box = Container.of_scene(scene.pos, scene.ptype, box_lo, box_hi, setup.list_radius, scene.period)
    stages = dict.fromkeys(STAGES, 0.0)
    ppe_its, steps = 0, 0
    next_sample = 0.0
    status, reason, diverged_at = "ok", "", None
    stopped_early = None
    umax = 0.0
    n_fluid = int(fluid.sum())
    lost = spilled = 0
    step_t, step_umax = [0.0], [float(np.sqrt((scene.vel[fluid] ** 2).sum(axis=1)).max()) if n_fluid else 0.0]
    lost_series, spilled_series = [0], [0]

    def sample(st):
        """Feed the scene's sampler st (and a 2.5D section's swirl)."""
        extra = {"swirl": st.swirl} if scene.swirl is not None else {}
        scene.sampler.sample(st.t, st.pos, st.vel, st.p, st.dirichlet, st.ptype == FLUID, **extra)

    sample(state)
    next_sample += scene.sample_interval
    if writer:
        writer.snapshot(state)
    try:
        while state.t < scene.end_time - 1e-12:
            dt = _time_step(cfg, scene.l0, scene.u_ref, umax, scene.nu)
            accel = scene.body_force(state.t, state.pos, state.vel, dt) if scene.body_force is not None else None
            state, info = advance(state, setup, dt, accel, scene.walls, scene.swirl)
            steps += 1
            ppe_its += info.ppe_iterations
            for k, v in info.stage_s.items():
                stages[k] += v
            umax, finite, outside = fluid_health(state.pos, state.vel, state.p, state.ptype, box.lo, box.hi)
            if outside:  # out of the container: take the particles out of the flow (kernel.escape), measure again
                pos, vel, p, ptype, n_spilled, n_lost = park_escaped(state.pos, state.vel, state.p, state.ptype, box,
                                                                     spilled + lost)
                state = replace(state, pos=pos, vel=vel, p=p, ptype=ptype)
                spilled, lost = spilled + n_spilled, lost + n_lost
                umax, finite, _ = fluid_health(state.pos, state.vel, state.p, state.ptype, box.lo, box.hi)
            step_t.append(state.t)
            step_umax.append(umax)
            why = _check(info, cfg, scene, umax, finite, lost, n_fluid, setup.tolerance)
            if why is not None:
                status, reason = "diverged", why
                diverged_at = {"step": state.step, "time_s": state.t}
                break
            if state.t >= next_sample - 1e-12:
                sample(state)
                lost_series.append(lost)
                spilled_series.append(spilled)
                next_sample += scene.sample_interval
                if scene.stop is not None and (why := scene.stop(state.t)) is not None:
                    stopped_early = {"time_s": state.t, "step": state.step, "reason": why}
                    break
            if writer:
                writer.maybe_snapshot(state)
    except MemoryError as exc:
        # particles of a blown-up step collapse into a few cells and the neighbour list cannot be allocated
        status = "diverged" if state.step > 0 else "failed"
        reason = f"blow-up inside step {state.step + 1}: neighbour list allocation failed ({exc})"
        diverged_at = {"step": state.step + 1, "time_s": state.t}
    except Exception as exc:  # noqa: BLE001 - a numerical failure is a result, not a crash
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
        diverged_at = {"step": state.step, "time_s": state.t}
    run_s = time.perf_counter() - t_run
    cpu_s = time.process_time() - cpu_run
    steps_series = StepSeries(t=np.asarray(step_t), max_speed=np.asarray(step_umax))
    metrics, series = scene.sampler.finish(steps_series) if scene.sampler.rows else ({}, {})
    if status != "ok":
        # a diverged or failed run measured nothing trustworthy: its window may be empty or end in the blow-up
        metrics = dict.fromkeys(metrics, float("nan"))
    metrics["lost_particles"] = lost
    metrics["lost_fraction"] = lost / n_fluid if n_fluid else 0.0
    metrics["spilled_particles"] = spilled
    metrics["spilled_fraction"] = spilled / n_fluid if n_fluid else 0.0
    series["lost_particles"] = np.asarray(lost_series, dtype=float)
    series["spilled_particles"] = np.asarray(spilled_series, dtype=float)
    profiles = scene.sampler.profiles() if scene.sampler.rows and hasattr(scene.sampler, "profiles") else {}
    n_all = int(scene.pos.shape[0])
    timings = {"wall_s": time.perf_counter() - wall0, "compile_s": compile_s, "run_s": run_s, "steps": steps,
               "particles": n_all, "fluid_particles": int(fluid.sum()),
               "us_per_particle_step": run_s / max(steps, 1) / n_all * 1e6,
               "ppe_iterations_mean": ppe_its / max(steps, 1), "simulated_s": state.t,
               # wall time of the time loop per simulated s (the historical name; it includes machine load)
               "cpu_s_per_simulated_s": run_s / state.t if state.t > 0 else float("nan"),
               # CPU time of the time loop (process time, every thread summed) and per simulated s
               "cpu_time_s": cpu_s,
               "cpu_time_s_per_simulated_s": cpu_s / state.t if state.t > 0 else float("nan"),
               "threads": numba.get_num_threads(), "threads_requested": cfg.run.threads, "stages_s": stages}
    sample_t = np.array([r[0] for r in scene.sampler.rows])
    result = RunResult(status=status, reason=reason, config=cfg, metrics=metrics, timings=timings,
                       timeseries={"t": sample_t, **series}, diverged_at=diverged_at,
                       info={**scene.info, "dt_s": _time_step(cfg, scene.l0, scene.u_ref, 0.0, scene.nu),
                             "ppe_solver": setup.solver, "ppe_tolerance": setup.tolerance,
                             **({"stopped_early": stopped_early} if stopped_early else {})},
                       profiles=profiles)
    if writer:
        writer.finish(state, result)
    return result


def run_record(config_dict: dict) -> dict:
    """Sweep entry point: nested config dict in, JSON record out (module level, so it pickles)."""
    from .config import from_dict

    return simulate(from_dict(config_dict)).to_record()


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump), exit status 2 like every refused input of the CLI."""

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m mps_opt.run", description="Run one MPS simulation.")
    p.add_argument("scene", help="scene name (still_water, dam_break, rotating_cylinder, scene_file) or a scene file "
                                 "ending in .toml (a path, or a shipped one: tilted_tank.toml; docs/scenes.md)")
    p.add_argument("--dim", help="2 or 3 (scene.dim)")
    p.add_argument("--dh", help="particle size / reference length (scene.dh)")
    p.add_argument("--source", help="source term: standard, kondo_koshizuka, tanaka_masunaga, khayyer_gotoh_hs, "
                                    "khayyer_gotoh_ecs")
    p.add_argument("--method", help="named method (source term, its parameters and kernel switches; "
                                    "mps_opt.methods): " + ", ".join(METHODS))
    p.add_argument("--beta", help="source.beta (selects kondo_koshizuka unless --source is given)")
    p.add_argument("--gamma", help="source.gamma")
    p.add_argument("--end-time", help="run.end_time in s")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="any config field")
    p.add_argument("--threads", help="numba threads (run.threads; capped at numba's NUMBA_NUM_THREADS)")
    p.add_argument("--out", help="run directory: config.toml, record.json, timeseries.csv, VTU + PVD "
                                 "(created; checked before any compute)")
    p.add_argument("--json", help="write the record to this file ('-' = stdout); its folder must exist")
    return p


def _parse_set(item: str) -> tuple[str, str]:
    """(key, raw value) of one `--set section.key=value`; ConfigError unless both section and key are named."""
    key, eq, value = item.partition("=")
    section, dot, name = key.strip().partition(".")
    if not eq or not dot or not section or not name:
        raise ConfigError(f"--set {item!r}: expected section.key=value")
    return key.strip(), value


def config_from_args(args: argparse.Namespace) -> Config:
    """Resolve CLI arguments into a validated Config (ConfigError on any bad value)."""
    overrides: dict = dict(_parse_set(item) for item in args.set)
    shorthands = {"method": "method.name", "dim": "scene.dim", "dh": "scene.dh", "beta": "source.beta", "gamma": "source.gamma",
                  "end_time": "run.end_time", "threads": "run.threads"}
    for attr, key in shorthands.items():
        value = getattr(args, attr)
        if value is not None:
            overrides[key] = value
    scene = args.scene
    if scene.endswith(".toml"):  # a scene file: the scene_file scene with scene.path (docs/scenes.md)
        if "scene.path" in overrides:
            raise ConfigError(f"scene file {scene!r} and --set scene.path={overrides['scene.path']}: give one of them")
        overrides["scene.path"] = os.path.abspath(scene) if os.path.isfile(scene) else scene
        scene = "scene_file"
    return resolve(scene, overrides, source=args.source)


def _thread_warning(cfg: Config) -> str | None:
    """Warning when run.threads asks for more threads than numba has (the run uses NUMBA_NUM_THREADS)."""
    if cfg.run.threads <= 1:
        return None
    import numba

    have = numba.config.NUMBA_NUM_THREADS
    if cfg.run.threads <= have:
        return None
    return (f"run.threads = {cfg.run.threads}: numba has {have} thread(s) (NUMBA_NUM_THREADS); running on {have}, "
            f"recorded as timings.threads (timings.threads_requested = {cfg.run.threads})")


def _deliver(result: RunResult, args: argparse.Namespace) -> None:
    """Give the record to the user: --json file or stdout. If the run directory or the --json file could not be
    written, the record goes to stdout instead (with the time series when the run directory lost it) and one
    warning line to stderr names what failed; the data is never lost silently."""
    from .io.atomic import write_atomic

    record = result.to_record()
    failed = []
    if args.out is not None and result.info.get("output_error"):
        failed.append(f"--out {args.out} ({result.info['output_error']})")
        record["timeseries"] = _clean({k: np.asarray(v).tolist() for k, v in result.timeseries.items()})
    if args.json not in (None, "-"):
        try:
            write_atomic(args.json, json.dumps(record, indent=2) + "\n")
        except OSError as exc:
            failed.append(f"--json {args.json} ({os_reason(exc)})")
    if args.json == "-" or failed:
        print(json.dumps(record, indent=2))
    if failed:
        print(f"warning: could not write {'; '.join(failed)}; the record is on stdout", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """CLI: validate the arguments and every output path (exit 2, one line), run, deliver the record; exit 0 if
    the run is ok, 1 if it diverged or failed."""
    args = _parser().parse_args(argv)
    try:
        cfg = config_from_args(args)
        check_out_dir(args.out)  # first: it creates the folder, which may be the --json file's
        check_json_path(args.json)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    warning = _thread_warning(cfg)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    result = simulate(cfg, args.out)
    if result.info.get("warning"):
        print(f"warning: {result.info['warning']}", file=sys.stderr)
    _deliver(result, args)
    m = ", ".join(f"{k}={v:.4g}" for k, v in result.metrics.items() if isinstance(v, float))
    t = result.timings
    print(f"{result.status}{(': ' + result.reason) if result.reason else ''} | {m} | {t['steps']} steps, "
          f"{t['particles']} particles, {t['us_per_particle_step']:.2f} us/particle-step, "
          f"{t['ppe_iterations_mean']:.1f} PPE its/step, compile {t['compile_s']:.1f} s", file=sys.stderr)
    return 0 if result.status == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
