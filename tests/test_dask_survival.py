"""The dask executors survive a killed worker: the scheduler reschedules its task on a live (or restarted) worker,
so the run gets its record and nothing is lost (robustness issue, item 1)."""
from __future__ import annotations

from fake_runs import SOLVER_VERSION, crash_once, make_designs
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import make_executor
from mps_opt.runs.store import RunStore


def test_dask_local_survives_a_killed_worker(tmp_path):
    marker = tmp_path / "died"
    designs = make_designs([0.1, 0.4], [0.2])
    designs[0]["run_config"]["run"]["exit_once"] = str(marker)
    store = RunStore(tmp_path / "sweep")
    with make_executor("dask-local", 2) as ex:
        summary = run_designs(designs, store, crash_once, ex, solver_version=SOLVER_VERSION, progress=False)
    assert marker.is_file(), "the worker was killed"
    assert summary["runs_lost"] == 0 and summary["runs_failed"] == 0 and summary["runs_computed"] == 2
