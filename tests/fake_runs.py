"""Fake deterministic run functions for the sweep tests (module-level: they pickle by reference).

``fake_run`` derives its record from ``run_config["source"]`` (beta, gamma): status ``diverged``
when beta + gamma > 1.5, optional ``run.sleep`` seconds, optional ``run.raise`` to fail, and
optional ``run.call_log`` file that gets one line per call (to prove a run was not recomputed).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
TESTS_DIR = Path(__file__).resolve().parent
# mps_opt is not installed in the venv: make it importable here, in spawned workers (they inherit
# sys.path) and in the subprocess of the resume test.
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

SOLVER_VERSION = "fake-1"


def make_designs(betas: list[float], gammas: list[float], *, sleep: float = 0.0,
                 call_log: str | None = None, raise_for: tuple[float, float] | None = None,
                 dh: float = 0.01) -> list[dict[str, Any]]:
    """Full-factorial beta x gamma designs in the shape run_designs expects."""
    designs = []
    for case, (beta, gamma) in enumerate((b, g) for b in betas for g in gammas):
        run: dict[str, Any] = {"t_end": 0.5, "case": case}
        if sleep:
            run["sleep"] = sleep
        if call_log:
            run["call_log"] = call_log
        if raise_for is not None and (beta, gamma) == raise_for:
            run["raise"] = True
        designs.append({
            "run_config": {"scene": {"name": "dam_break", "dh": dh},
                           "source": {"name": "kondo", "beta": beta, "gamma": gamma},
                           "run": run},
            "labels": {"beta": beta, "gamma": gamma, "dh": dh},
        })
    return designs


def fake_run(run_config: dict) -> dict:
    """Deterministic record from (beta, gamma); diverges for beta + gamma > 1.5."""
    run = run_config.get("run", {})
    if run.get("call_log"):
        with open(run["call_log"], "a", encoding="utf-8") as fh:  # O_APPEND: one line per call
            fh.write(f"{run.get('case')}\n")
    if run.get("sleep"):
        time.sleep(run["sleep"])
    beta = run_config["source"]["beta"]
    gamma = run_config["source"]["gamma"]
    if run.get("raise"):
        raise ValueError(f"boom at beta={beta} gamma={gamma}")
    if beta + gamma > 1.5:
        return {"status": "diverged", "reason": "pressure blow-up at t=0.12",
                "metrics": {"pressure_rms": math.inf, "surface_error": math.nan,
                            "energy_drift": 1e300 * (beta + gamma)},
                "timings": {"total_s": 0.01, "solve_s": 0.005}}
    return {"status": "ok", "reason": None,
            "metrics": {"pressure_rms": math.sqrt(beta) * 0.1 + gamma ** 3 / 7.0,
                        "surface_error": abs(beta - gamma) / 3.0 + 1e-17,
                        "energy_drift": math.sin(beta) * math.exp(-gamma)},
            "timings": {"total_s": 0.01, "solve_s": 0.005}}


def probe_worker(run_config: dict) -> dict:
    """Record of the worker's thread settings (numba threads, env) and pid."""
    import numba

    env = os.environ.get("NUMBA_NUM_THREADS")
    return {"status": "ok", "reason": None,
            "metrics": {"numba_threads": float(numba.get_num_threads()),
                        "env_numba_threads": float(env) if env else math.nan,
                        "pid": float(os.getpid())},
            "timings": {}}


def touch_warmup(directory: str) -> None:
    """Warm-up hook: leaves a file named after the worker pid (use via functools.partial)."""
    Path(directory, f"warm-{os.getpid()}").write_text("warm\n")


def not_a_dict(run_config: dict) -> Any:
    """A broken run_fn that returns the wrong type."""
    return [1, 2, 3]


def crash_worker(run_config: dict) -> dict:
    """Kills its worker process (like a segfault or the OOM killer) when ``run.exit_worker``."""
    if run_config["run"].get("exit_worker"):
        os._exit(3)
    return fake_run(run_config)


def exits(run_config: dict) -> dict:
    """A broken run_fn that calls sys.exit."""
    sys.exit(7)


# --------------------------------------------------------------------------- fake still water

FAKE_INPUTS: dict[str, tuple[float, float, bool, float]] = {
    "source.beta": (0.0, 1.0, False, 0.3), "source.gamma": (0.0, 1.0, False, 0.5),
    "source.relaxation": (0.0, 1.0, False, 0.4), "source.compressibility": (1e-11, 1e-8, True, 0.6),
    "kernel.re_laplacian": (1.5, 5.0, False, 0.5), "kernel.shifting": (0.0, 0.5, False, 0.1),
    "run.courant": (0.0, 2.0, False, 0.15),
}
"""Run-config keys the fake still-water run reads (when the config has them): the interval (log or not)
mapped to t in [0, 1] and the centre c in t; any study axis among them changes the fake metrics."""


def _unit(value: float, lo: float, hi: float, log: bool) -> float:
    if log:
        value = max(value, lo)
        return (math.log10(value) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
    return (value - lo) / (hi - lo)


def _noise(*values: float) -> float:
    """Deterministic pseudo-noise in [-1, 1) from the values (sha256 of their repr)."""
    import hashlib

    digest = hashlib.sha256(repr(tuple(values)).encode()).digest()
    return int.from_bytes(digest[:8], "little") / 2.0**63 - 1.0


def fake_still_water(run_config: dict) -> dict:
    """Deterministic still-water-like record (the sweep's objective metrics) from the inputs in FAKE_INPUTS.

    t per input present, q = sum (t - c)^2; the metrics grow with q and with scene.dh, plus a few % of
    pseudo-noise; diverged when the source's second parameter exceeds its first by more than 0.75 (in t).
    """
    t, source_t = [], []
    q = 0.0
    for key, (lo, hi, log, centre) in FAKE_INPUTS.items():
        section, _, name = key.partition(".")
        value = (run_config.get(section) or {}).get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            ti = _unit(float(value), lo, hi, log)
            t.append(ti)
            q += (ti - centre) ** 2
            if section == "source":
                source_t.append(ti)
    dh = float(run_config["scene"]["dh"])
    n1, n2, n3 = _noise(*t, dh, 1), _noise(*t, dh, 2), _noise(*t, dh, 3)
    timings = {"wall_s": 0.01 + dh, "run_s": 0.01, "steps": 10, "particles": 100}
    if len(source_t) >= 2 and source_t[1] - source_t[0] > 0.75:
        return {"status": "diverged", "reason": "max speed above 10 sqrt(g h) at t = 0.1 s",
                "metrics": {"max_velocity": 10.5, "gradient_error_pct": math.nan, "compression_ratio": math.nan,
                            "pressure_std_pct": math.nan, "pressure_scatter_pct": math.nan,
                            "probe_mean_error_pct": math.nan},
                "timings": timings}
    scale = 1.0 + 4.0 * dh
    return {"status": "ok", "reason": None,
            "metrics": {"max_velocity": (0.02 + 0.3 * q) * scale * (1.0 + 0.05 * n1),
                        "gradient_error_pct": (0.08 + 0.4 * q) * scale * (1.0 + 0.05 * n2),
                        "compression_ratio": 1.0 - 0.08 * q + 0.002 * n3,
                        "pressure_std_pct": (0.15 + 1.5 * q) * scale * (1.0 + 0.15 * n3),
                        "pressure_scatter_pct": 1.0 + q, "probe_mean_error_pct": -0.5 * q},
            "timings": timings}


def run_fake_study(study, out: Path) -> dict:
    """Every design run of ``study`` through ``fake_still_water`` (serial, into ``out``), then ``report DIR``'s
    analysis and report (``report_study``: the study read back from config.toml, no simulation); the summary."""
    from mps_opt import SOLVER_VERSION as solver_version
    from mps_opt.runs.driver import run_designs
    from mps_opt.runs.executors import SerialExecutor
    from mps_opt.sweep.pipeline import report_study, write_config
    from mps_opt.runs.store import RunStore
    from mps_opt.study.definition import expand

    out.mkdir(parents=True, exist_ok=True)
    write_config(study, out)
    run_designs(expand(study), RunStore(out), fake_still_water, SerialExecutor(), solver_version=solver_version,
                progress=False)
    return report_study(out)


_FAKE_TAIL = """
[surrogate]
restarts = 1
{objectives}
[filter]
{filter}
[select]
rule = "best_score"
[report]
figure_runs = false
"""
_FILTER = '''max_velocity = "< 0.5"
gradient_error_pct = "< 0.3"
compression_ratio = "> 0.9"'''
_TWO_OBJECTIVES = """
[surrogate.objectives.gradient_error_pct]
log = true
clip = 100.0
[surrogate.objectives.pressure_std_pct]
log = true
clip = 100.0
"""

FAKE_STUDIES: dict[str, str] = {
    "d1": """schema = 1
[study]
name = "fake-d1"
scene = "still_water"
dh = [0.05, 0.04]
[study.levels]
gamma = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1.0]
[study.log]
gamma = true
[study.set]
"source.name" = "tanaka_masunaga"
"scene.height" = 0.1
"run.end_time" = 0.1
""" + _FAKE_TAIL.format(objectives="", filter=_FILTER),
    "d3": """schema = 1
[study]
name = "fake-d3"
scene = "still_water"
dh = [0.05]
design = "lhs"
design_size = 20
seed = 3
[study.ranges]
"source.relaxation" = [0.2, 1.0]
"source.compressibility" = [1e-11, 1e-8]
"run.courant" = [0.1, 0.5]
[study.log]
"source.compressibility" = true
[study.set]
"source.name" = "standard"
"scene.height" = 0.1
"run.end_time" = 0.1
""" + _FAKE_TAIL.format(objectives=_TWO_OBJECTIVES, filter='gradient_error_pct = "< 0.3"'),
    "d4": """schema = 1
[study]
name = "fake-d4"
scene = "still_water"
dh = [0.05]
design = "sobol"
design_size = 32
seed = 4
[study.ranges]
beta = [0.1, 1.0]
gamma = [0.1, 1.0]
"kernel.shifting" = [0.0, 0.1]
"run.courant" = [0.1, 0.5]
[study.set]
"scene.height" = 0.1
"run.end_time" = 0.1
""" + _FAKE_TAIL.format(objectives=_TWO_OBJECTIVES, filter='gradient_error_pct = "< 0.3"'),
}
"""Small studies of 1, 3 and 4 inputs (a log axis, LHS and Sobol' designs) for the fake still-water run."""


def fake_study(name: str, directory: Path):
    """FAKE_STUDIES[name] written to ``directory`` and loaded (the path is the study's source)."""
    from mps_opt.study.definition import load_study

    path = directory / f"fake-{name}.toml"
    path.write_text(FAKE_STUDIES[name])
    return load_study(path)


def crash_once(run_config: dict) -> dict:
    """Kills its worker the first time it runs a config with ``run.exit_once = PATH`` (creating PATH), then runs
    normally: a worker lost once, as a cluster scheduler would retry."""
    marker = run_config["run"].get("exit_once")
    if marker and not os.path.exists(marker):
        Path(marker).write_text("died\n")
        os._exit(3)
    return fake_run(run_config)
