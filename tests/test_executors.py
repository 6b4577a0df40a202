"""Executors: registry, identical records on serial / process / dask, single-threaded workers,
failure handling and progress output of the driver."""

from __future__ import annotations

import functools
import io
import os
from pathlib import Path

import pytest

import fake_runs
from fake_runs import SOLVER_VERSION, fake_run, make_designs, probe_worker, touch_warmup
from mps_opt.runs.driver import execute_run, run_designs
from mps_opt.runs.executors import EXECUTORS, SerialExecutor, make_executor
from mps_opt.runs.store import RunStore, run_key

# 6 runs: 4 ok, 1 diverged (0.9 + 0.8 > 1.5), 1 raising
DESIGNS = make_designs([0.2, 0.5, 0.9], [0.3, 0.8], raise_for=(0.2, 0.8))


def _comparable(store: RunStore, designs: list[dict]) -> dict[str, dict]:
    """Records without per-execution provenance (pid, host, wall time, traceback)."""
    out = {}
    for d in designs:
        key = run_key(d["run_config"], SOLVER_VERSION)
        rec = store.read(key)
        out[key] = {k: rec[k] for k in ("status", "reason", "metrics", "timings")}
    return out


def _sweep(tmp_path: Path, name: str, executor, designs=DESIGNS, run_fn=fake_run, **kw) -> tuple:
    store = RunStore(tmp_path / name)
    summary = run_designs(designs, store, run_fn, executor, solver_version=SOLVER_VERSION,
                          progress=False, **kw)
    return store, summary


@pytest.fixture(scope="module")
def warm_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("warm")


@pytest.fixture(scope="module")
def process_executor(warm_dir):
    """One 2-worker process pool shared by the tests of this module (spawn is not free)."""
    with make_executor("process", 2, warmup=functools.partial(touch_warmup, str(warm_dir))) as ex:
        yield ex


# --------------------------------------------------------------------------- registry


def test_registry_and_argument_errors():
    assert set(EXECUTORS) == {"serial", "process", "dask-local", "dask"}
    with pytest.raises(ValueError, match="dask-local.*process.*serial"):
        make_executor("threads", 2)
    with pytest.raises(ValueError, match="workers"):
        make_executor("process", 0)
    with pytest.raises(ValueError, match="scheduler"):
        make_executor("dask", 2)
    with pytest.raises(TypeError):
        EXECUTORS["mine"] = EXECUTORS["serial"]  # read-only registry


def test_serial_executor_future_semantics():
    ex = SerialExecutor()
    assert ex.submit(pow, 2, 10).result() == 1024
    fut = ex.submit(int, "x")
    assert isinstance(fut.exception(), ValueError)
    ex.shutdown()
    with pytest.raises(RuntimeError):
        ex.submit(pow, 2, 3)


# --------------------------------------------------------------------------- same records


def test_process_matches_serial_and_runs_single_threaded(tmp_path, process_executor, warm_dir):
    with make_executor("serial", 1) as ex:
        serial_store, serial_summary = _sweep(tmp_path, "serial", ex)
    process_store, process_summary = _sweep(tmp_path, "process", process_executor)
    assert serial_summary == process_summary == {
        "runs_total": 6, "runs_reused": 0, "runs_computed": 6, "runs_diverged": 1,
        "runs_failed": 1, "corrupt_recomputed": 0, "runs_lost": 0}
    assert _comparable(process_store, DESIGNS) == _comparable(serial_store, DESIGNS)

    probe_store, _ = _sweep(tmp_path, "probe", process_executor, run_fn=probe_worker)
    probes = [r["metrics"] for r in _comparable(probe_store, DESIGNS).values()]
    assert {(p["numba_threads"], p["env_numba_threads"]) for p in probes} == {(1.0, 1.0)}
    worker_pids = {int(p["pid"]) for p in probes}
    warmed = {int(p.name.split("-")[1]) for p in warm_dir.iterdir()}
    assert worker_pids <= warmed and os.getpid() not in worker_pids
    assert len(warmed) <= 2  # once per worker process


def test_dask_local_matches_process(tmp_path, process_executor):
    numba_env = os.environ.get("NUMBA_NUM_THREADS")
    process_store, _ = _sweep(tmp_path, "process", process_executor)
    warm = tmp_path / "warm"
    warm.mkdir()
    with make_executor("dask-local", 2, warmup=functools.partial(touch_warmup, str(warm))) as ex:
        dask_store, summary = _sweep(tmp_path, "dask", ex)
        # the same (fn, config) submitted twice is computed twice (pure=False, no de-duplication)
        futs = [ex.submit(execute_run, probe_worker, DESIGNS[0]["run_config"]) for _ in range(4)]
        probes = [f.result() for f in futs]
    assert summary["runs_computed"] == 6 and summary["runs_lost"] == 0
    assert _comparable(dask_store, DESIGNS) == _comparable(process_store, DESIGNS)
    assert {(p["metrics"]["numba_threads"], p["metrics"]["env_numba_threads"])
            for p in probes} == {(1.0, 1.0)}
    assert len(list(warm.iterdir())) == 2  # warm-up ran on both workers
    assert os.environ.get("NUMBA_NUM_THREADS") == numba_env  # this process's env is untouched


# --------------------------------------------------------------------------- failures


def test_raising_run_becomes_failed_record(tmp_path, process_executor):
    store, summary = _sweep(tmp_path, "fail", process_executor)
    key = run_key(DESIGNS[1]["run_config"], SOLVER_VERSION)
    record = store.read(key)
    assert record["status"] == "failed"
    assert record["reason"] == "ValueError: boom at beta=0.2 gamma=0.8"
    assert "Traceback" in record["traceback"] and record["metrics"] == {}
    assert record["sweep"]["key"] == key and record["sweep"]["run_config"] == \
        DESIGNS[1]["run_config"]
    assert summary["runs_failed"] == 1

    # a stored failure is reused by default and recomputed on request
    again = run_designs(DESIGNS, store, fake_run, process_executor,
                        solver_version=SOLVER_VERSION, progress=False)
    assert (again["runs_reused"], again["runs_computed"]) == (6, 0)
    retried = run_designs(DESIGNS, store, fake_run, process_executor,
                          solver_version=SOLVER_VERSION, progress=False, retry_failed=True)
    assert (retried["runs_reused"], retried["runs_computed"], retried["runs_failed"]) == (5, 1, 1)


def test_bad_run_fns(tmp_path):
    with make_executor("serial", 1) as ex:
        store, summary = _sweep(tmp_path, "bad", ex, designs=DESIGNS[:2],
                                run_fn=fake_runs.not_a_dict)
        assert summary["runs_failed"] == 2
        rec = store.read(run_key(DESIGNS[0]["run_config"], SOLVER_VERSION))
        assert rec["status"] == "failed" and "not a dict" in rec["reason"]
        _, summary = _sweep(tmp_path, "exit", ex, designs=DESIGNS[:1], run_fn=fake_runs.exits)
        assert summary["runs_failed"] == 1  # sys.exit in run_fn does not end the sweep
        with pytest.raises(TypeError, match="module-level"):
            _sweep(tmp_path, "lambda", ex, run_fn=lambda cfg: fake_run(cfg))


# --------------------------------------------------------------------------- progress


def test_progress_lines_when_ci(tmp_path, monkeypatch):
    monkeypatch.setenv("CI", "true")
    stream = io.StringIO()
    with make_executor("serial", 1) as ex:
        store = RunStore(tmp_path)
        run_designs(DESIGNS[:3], store, fake_run, ex, solver_version=SOLVER_VERSION,
                    progress_stream=stream)
        lines = stream.getvalue().splitlines()
        assert len(lines) == 3
        assert lines[0].startswith("[1/3] ok=1 diverged=0 failed=0 eta ")
        assert lines[1].startswith("[2/3] ok=1 diverged=0 failed=1 eta ")
        assert lines[2].startswith("[3/3] ok=2 diverged=0 failed=1 eta 0s")
        for line, design in zip(lines, DESIGNS[:3]):  # each line names its run by the design's labels
            assert f"beta={design['labels']['beta']:g} " in line and f"gamma={design['labels']['gamma']:g} " in line
        assert "failed: " in lines[1]  # and says why a run did not finish ok
        assert all(" s (" in line for line in lines)  # and how long each took

        monkeypatch.delenv("CI")
        bar = io.StringIO()
        run_designs(DESIGNS[:4], store, fake_run, ex, solver_version=SOLVER_VERSION,
                    progress="bar", progress_stream=bar)
        assert "4/4" in bar.getvalue() and "ok=3" in bar.getvalue()
        quiet = io.StringIO()
        run_designs(DESIGNS[:4], store, fake_run, ex, solver_version=SOLVER_VERSION,
                    progress=False, progress_stream=quiet)
        assert quiet.getvalue() == ""


def test_run_killing_its_worker_fails_after_retries(tmp_path):
    """The pool is rebuilt after each worker death; the run that kills its worker every time gets a
    failed record after WORKER_RETRIES re-submissions, the other run is unaffected."""
    from mps_opt.runs.executors import WORKER_RETRIES

    designs = make_designs([0.1], [0.2, 0.3])
    designs[0]["run_config"]["run"]["exit_worker"] = True
    with make_executor("process", 1) as ex:
        store, summary = _sweep(tmp_path, "lost", ex, designs=designs,
                                run_fn=fake_runs.crash_worker)
        assert ex.restarts == WORKER_RETRIES + 1
    assert summary["runs_lost"] == 0 and summary["runs_failed"] == 1
    assert summary["runs_total"] == summary["runs_reused"] + summary["runs_computed"] + \
        summary["runs_lost"]
    record = store.read(run_key(designs[0]["run_config"], SOLVER_VERSION))
    assert record["status"] == "failed"
    assert record["reason"].startswith(f"worker process died {WORKER_RETRIES + 1} times")
    assert "exit status 3" in record["reason"] and "BrokenProcessPool" in record["reason"]
    assert store.read(run_key(designs[1]["run_config"], SOLVER_VERSION))["status"] == "ok"


def test_dask_joins_existing_cluster(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        with make_executor("dask", 1, scheduler=cluster.scheduler_address) as ex:
            store, summary = _sweep(tmp_path, "join", ex, designs=DESIGNS[:3])
            probe = ex.submit(execute_run, probe_worker, DESIGNS[0]["run_config"]).result()
    assert summary["runs_computed"] == 3
    assert probe["metrics"]["numba_threads"] == 1.0  # init_worker ran on the joined worker
