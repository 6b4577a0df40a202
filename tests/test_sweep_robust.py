"""Robustness of the sweep plumbing: a killed pool worker (pool rebuilt, runs resubmitted, retry limit),
partial analyses that never replace fuller ones, damaged-but-valid-JSON records, workers that end with
a killed sweep, the run-directory lock, refused report / --out directories, and file modes.

Processes that must die are subprocesses; the real-solver tests use a 9-run study of 0.05 s runs.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.resources
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fake_runs import REPO_ROOT, SOLVER_VERSION, TESTS_DIR, fake_run, make_designs
from mps_opt.runs import store as store_mod
from mps_opt.sweep.cli import main
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import UNBLAMED_BREAKAGES, make_executor
from mps_opt.runs.store import DirBusyError, DirLock, RunStore, run_key

# --------------------------------------------------------------------------- helpers


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


def _tiny_study(directory: Path, *, end_time: float = 0.05, figure_runs: bool = False) -> Path:
    """The smoke study cut to one d/h (9 runs of ``end_time`` s), as a study file in ``directory``."""
    text = importlib.resources.files("mps_opt.studies").joinpath("smoke.toml").read_text()
    for old, new in (('name = "smoke"', 'name = "tiny"'), ("dh = [0.1, 0.125]", "dh = [0.125]"),
                     ('"run.end_time" = 0.2', f'"run.end_time" = {end_time}'),
                     ("figure_runs = true", f"figure_runs = {str(figure_runs).lower()}")):
        assert old in text, old
        text = text.replace(old, new)
    path = directory / "tiny.toml"
    path.write_text(text)
    return path


def _children(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc/<pid>/task/*/children)."""
    out: list[int] = []
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        with contextlib.suppress(OSError):
            out += [int(x) for x in f.read_text().split()]
    return out


def _is_worker(pid: int) -> bool:
    with contextlib.suppress(OSError):
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    return False


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie counts as gone: init may be slow to reap it)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


def _wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None, what: str = ""):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"process ended before {what}: rc={proc.returncode}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _records(root: Path) -> list[Path]:
    return sorted((root / "records").glob("*.json")) if (root / "records").is_dir() else []


def _popen(cmd: list[str], logs: Path) -> subprocess.Popen:
    """Start ``cmd`` in its own session, stdout / stderr to files under ``logs`` (pipes would keep
    the test waiting for orphaned children that inherited them)."""
    logs.mkdir(parents=True, exist_ok=True)
    with open(logs / "stdout", "w") as out, open(logs / "stderr", "w") as err:
        return subprocess.Popen(cmd, stdout=out, stderr=err, text=True, start_new_session=True)


def _output(logs: Path) -> tuple[str, str]:
    return (logs / "stdout").read_text(), (logs / "stderr").read_text()


@contextlib.contextmanager
def _reaped(proc: subprocess.Popen):
    """SIGKILL the process group (session) of a subprocess the test started, whatever happens:
    also any orphaned child left in it."""
    try:
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _sweep_cmd(study: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "mps_opt.sweep", "--study", str(study), "--out", str(out),
            "--progress", "lines", *extra]


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory) -> Path:
    """A finished 9-run study directory (serial executor, in-process)."""
    base = tmp_path_factory.mktemp("tiny")
    out = base / "run"
    code, stdout, stderr = _run(["--study", str(_tiny_study(base)), "--out", str(out),
                                 "--executor", "serial", "--progress", "off"])
    assert code == 0, stdout + stderr
    return out


# --------------------------------------------------------------------------- 1. dead pool worker

_KILL_SCRIPT = """
import sys
sys.path[:0] = [{tests!r}, {root!r}]
from fake_runs import SOLVER_VERSION, fake_run, make_designs
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import make_executor
from mps_opt.runs.store import RunStore

if __name__ == "__main__":
    store = RunStore(sys.argv[1])
    with make_executor("process", 2) as ex:
        first = run_designs(make_designs([0.1, 0.4, 0.7, 1.0], [0.2, 0.5, 0.9], sleep=0.4,
                                         call_log=sys.argv[2]), store, fake_run, ex,
                            solver_version=SOLVER_VERSION, progress="lines")
        # like the figure runs: more work for the same (rebuilt) executor afterwards
        second = run_designs(make_designs([0.3], [0.3, 0.6]), store, fake_run, ex,
                             solver_version=SOLVER_VERSION, progress=False)
        print("RESULT", first["runs_lost"], first["runs_failed"], second["runs_computed"],
              ex.restarts, flush=True)
"""


def test_killed_worker_rebuilds_the_pool_and_resubmits(tmp_path):
    root, call_log = tmp_path / "sweep", tmp_path / "calls.log"
    script = tmp_path / "kill_script.py"
    script.write_text(_KILL_SCRIPT.format(tests=str(TESTS_DIR), root=str(REPO_ROOT)))
    proc = _popen([sys.executable, str(script), str(root), str(call_log)], tmp_path / "logs")
    with _reaped(proc):
        _wait_for(lambda: len(_records(root)) >= 3, 90, proc, "3 records")
        workers = [p for p in _children(proc.pid) if _is_worker(p)]
        assert workers
        os.kill(workers[0], signal.SIGKILL)
        proc.wait(timeout=120)
    stdout, stderr = _output(tmp_path / "logs")
    assert proc.returncode == 0, stderr
    lost, failed, second, restarts = map(int, stdout.split("RESULT")[1].split())
    assert (lost, failed, second, restarts) == (0, 0, 2, 1)
    assert " lost" not in stdout and "Traceback" not in stderr
    assert "died (killed by SIGKILL)" in stderr
    store = RunStore(root)
    designs = make_designs([0.1, 0.4, 0.7, 1.0], [0.2, 0.5, 0.9], sleep=0.4, call_log=str(call_log))
    statuses = [store.read(run_key(d["run_config"], SOLVER_VERSION))["status"] for d in designs]
    assert statuses.count("diverged") == 2 and statuses.count("ok") == 10
    calls = call_log.read_text().split()
    assert set(calls) == {str(i) for i in range(12)}  # every run ran ...
    assert len(calls) <= 12 + 2  # ... and only the (at most 2) runs in the broken pool twice


def test_a_broken_pools_worker_starts_no_further_call(monkeypatch):
    """Between CPython failing a broken pool's futures and terminating its surviving workers, a worker may
    take the next call off the call queue; it must refuse it (not run it, not report it as started), or
    the call runs twice once resubmitted."""
    import multiprocessing

    from mps_opt.runs import healing_pool

    ran, started = [], multiprocessing.get_context("spawn").SimpleQueue()
    halted = multiprocessing.get_context("spawn").RawValue("b", 0)
    monkeypatch.setattr(healing_pool, "_STARTED", started)
    monkeypatch.setattr(healing_pool, "_HALTED", halted)
    assert healing_pool._tracked_call(7, ran.append, (1,), {}) is None and ran == [1]
    assert started.get()[1] == 7
    halted.value = 1
    with pytest.raises(healing_pool._PoolHalted):
        healing_pool._tracked_call(8, ran.append, (2,), {})
    assert ran == [1] and started.empty()


def test_pool_gives_up_when_workers_die_at_start_up(tmp_path):
    """Breakages no run can be blamed for (here: the warm-up kills every worker) are retried a
    bounded number of times; then the runs are lost (no record), not failed, and nothing hangs."""
    designs = make_designs([0.1], [0.2, 0.3])
    store = RunStore(tmp_path)
    with make_executor("process", 1, warmup=functools.partial(os._exit, 5)) as ex:
        summary = run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                              progress=False)
        assert ex.restarts == UNBLAMED_BREAKAGES + 1
    assert summary["runs_lost"] == 2 and summary["runs_computed"] == 0
    assert store.keys() == []


def test_cli_survives_a_killed_worker_including_figure_runs(tmp_path):
    """The issue's reproduction: kill -9 one worker of a CLI sweep once records exist."""
    out = tmp_path / "out"
    study = _tiny_study(tmp_path, end_time=0.6, figure_runs=True)
    proc = _popen(_sweep_cmd(study, out, "--workers", "2"), tmp_path / "logs")
    with _reaped(proc):
        _wait_for(lambda: len(_records(out)) >= 2, 120, proc, "2 records")
        workers = [p for p in _children(proc.pid) if _is_worker(p)]
        os.kill(workers[0], signal.SIGKILL)
        proc.wait(timeout=300)
    stdout, stderr = _output(tmp_path / "logs")
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "PARTIAL" not in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs_missing"] == 0 and summary["partial"] is False
    assert summary["runs_computed"] == 9 and summary["runs_failed"] == 0
    assert summary["figure_runs"]["computed"] == 2 and summary["figure_runs"]["missing"] == 0


# --------------------------------------------------------------------------- 1b. partial analyses


def test_partial_report_keeps_the_fuller_analysis(tiny_dir, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(tiny_dir, run)
    full_results = (run / "results.parquet").read_bytes()
    full_surrogates = (run / "surrogates.pkl").read_bytes()
    records = [p for p in _records(run) if "holdout" not in json.loads(p.read_text())["sweep"]["labels"]]
    for p in records[:4]:  # four design runs (the held-out runs are not part of the design's count)
        p.rename(tmp_path / p.name)

    code, stdout, _ = _run(["report", str(run)])
    assert code == 1
    assert "PARTIAL: 4 of 9 runs missing" in stdout and "results.partial.parquet" in stdout
    summary = json.loads((run / "summary.json").read_text())
    assert summary["partial"] is True and summary["runs_missing"] == 4
    assert summary["results_file"] == "results.partial.parquet"
    assert summary["surrogates_file"] == "surrogates.partial.pkl"
    assert (run / "results.parquet").read_bytes() == full_results  # the fuller files are untouched
    assert (run / "surrogates.pkl").read_bytes() == full_surrogates
    assert (run / "results.partial.parquet").is_file() and (run / "surrogates.partial.pkl").is_file()

    for p in records[:4]:  # records back (as a resumed sweep would write them): full again
        (tmp_path / p.name).rename(p)
    code, stdout, _ = _run(["report", str(run)])
    assert code == 0 and "PARTIAL" not in stdout
    summary = json.loads((run / "summary.json").read_text())
    assert summary["partial"] is False and summary["results_file"] == "results.parquet"
    assert not (run / "results.partial.parquet").exists()
    assert not (run / "surrogates.partial.pkl").exists()


def test_first_partial_analysis_uses_the_main_names(tmp_path):
    """No fuller table to protect: a partial analysis is written as results.parquet (flagged)."""
    from mps_opt.sweep.pipeline import _output_names

    assert _output_names(tmp_path, 3, 18) == ("results.parquet", "surrogates.pkl")


# --------------------------------------------------------------------------- 2. damaged records


def _serial_sweep(store: RunStore, designs: list[dict]) -> dict:
    with make_executor("serial", 1) as ex:
        return run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                           progress=False)


def test_damaged_valid_json_records_are_quarantined_and_recomputed(tmp_path):
    call_log = tmp_path / "calls.log"
    designs = make_designs([0.2, 0.5, 0.8], [0.1, 0.3], call_log=str(call_log))
    store = RunStore(tmp_path / "sweep")
    assert _serial_sweep(store, designs)["runs_computed"] == 6
    keys = [run_key(d["run_config"], SOLVER_VERSION) for d in designs]
    good = [store.read(k) for k in keys]

    store.path(keys[0]).write_text(json.dumps({"status": "ok"}))
    store.path(keys[1]).write_text(json.dumps({**good[1], "status": "bogus"}))
    shutil.copyfile(store.path(keys[3]), store.path(keys[2]))  # another point's record
    edited = json.loads(json.dumps(good[4]))
    edited["sweep"]["run_config"]["source"]["beta"] = 0.25  # config no longer hashes to the key
    store.path(keys[4]).write_text(json.dumps(edited))

    df = store.gather(designs, solver_version=SOLVER_VERSION)
    assert list(df["status"]) == ["corrupt", "corrupt", "corrupt", "ok", "corrupt", "ok"]
    reasons = list(df["reason"])
    assert "no metrics" in reasons[0] and "'bogus'" in reasons[1]
    assert keys[3] in reasons[2] and "hashes to" in reasons[4]

    before = len(call_log.read_text().split())
    summary = _serial_sweep(store, designs)
    assert summary["corrupt_recomputed"] == 4 and summary["runs_computed"] == 4
    assert summary["runs_reused"] == 2  # keys[3] and keys[5] were intact
    assert len(call_log.read_text().split()) == before + 4
    assert sorted(p.name for p in store.corrupt_dir.iterdir()) == sorted(
        f"{k}.json.bad" for k in keys[:3] + keys[4:5])
    for key, record in zip(keys, good):
        assert store.read(key)["metrics"] == record["metrics"]


def test_hand_written_record_without_sweep_block_is_accepted(tmp_path):
    store = RunStore(tmp_path)
    store.write("abcdef0123456789", {"status": "diverged", "metrics": {}})
    store.write("0123456789abcdef", {"status": "ok", "metrics": {"m": 1.0}})
    assert store.scan(["abcdef0123456789", "0123456789abcdef"]) == (
        {"abcdef0123456789", "0123456789abcdef"}, [])


# --------------------------------------------------------------------------- 3. orphaned workers


def _start_and_wait_for_workers(tmp_path: Path) -> tuple[subprocess.Popen, list[int]]:
    out = tmp_path / "out"
    study = _tiny_study(tmp_path, end_time=3.0)
    proc = _popen(_sweep_cmd(study, out, "--workers", "2"), tmp_path / "logs")
    try:
        workers = _wait_for(lambda: len(w := [p for p in _children(proc.pid) if _is_worker(p)]) >= 2 and w,
                            120, proc, "2 pool workers")
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
    time.sleep(0.5)  # let them get into their initializer / first run
    return proc, [*workers, *[p for p in _children(proc.pid) if p not in workers]]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["sigkill", "sigterm"])
def test_workers_end_with_the_sweep(tmp_path, sig):
    proc, children = _start_and_wait_for_workers(tmp_path)
    with _reaped(proc):  # (afterwards SIGKILLs any survivor: they stay in the session)
        os.kill(proc.pid, sig)  # the main process only, not its process group
        proc.wait(timeout=60)
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        survivors = [p for p in children if _alive(p)]
    stdout, stderr = _output(tmp_path / "logs")
    assert survivors == [], f"children {survivors} outlived the sweep ({sig.name})"
    if sig == signal.SIGTERM:
        assert proc.returncode == 143
        assert stderr.strip().splitlines()[-1].startswith("interrupted: finished runs are kept")
        assert "Traceback" not in stderr
    else:
        assert proc.returncode == -signal.SIGKILL


# --------------------------------------------------------------------------- 4. directory lock

_HOLDER = """
import sys, time
sys.path.insert(0, {root!r})
from mps_opt.runs.store import DirLock
lock = DirLock(sys.argv[1]).acquire()
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
"""


def _hold_lock(directory: Path, seconds: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER.format(root=str(REPO_ROOT)), str(directory),
                             str(seconds)], stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_second_sweep_or_report_is_refused_while_locked(tiny_dir, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    holder = _hold_lock(out, 60)
    with _reaped(holder):
        code, stdout, stderr = _run(["--study", "smoke", "--out", str(out)])
        assert code == 2 and stdout == ""
        assert _one_error_line(stderr) == (f"error: {out} is in use by another sweep (pid {holder.pid}); "
                                           "wait for it or pass --wait")
        assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing computed or written
        holder.kill()  # SIGKILL: the kernel drops the flock
        holder.wait()
        with DirLock(out).acquire():
            pass

    holder = _hold_lock(tiny_dir, 60)
    with _reaped(holder):
        code, _, stderr = _run(["report", str(tiny_dir)])
        assert code == 2 and "is in use by another sweep" in _one_error_line(stderr)


def test_wait_blocks_until_the_lock_is_free(tiny_dir):
    holder = _hold_lock(tiny_dir, 1.5)
    with _reaped(holder):
        t0 = time.monotonic()
        code, stdout, stderr = _run(["report", str(tiny_dir), "--wait"])
        assert code == 0, stderr
        assert time.monotonic() - t0 > 1.0
        assert stderr.startswith(f"waiting: {tiny_dir} is in use by another sweep (pid {holder.pid})")
    holder = _hold_lock(tiny_dir, 60)
    with _reaped(holder):
        with pytest.raises(DirBusyError) as info:
            DirLock(tiny_dir).acquire()
        assert info.value.pid == holder.pid


# --------------------------------------------------------------------------- 5./6. refused directories


@pytest.mark.parametrize("with_records_dir", [False, True])
def test_report_without_records_creates_nothing(tmp_path, tiny_dir, with_records_dir):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(tiny_dir / "config.toml", run / "config.toml")
    if with_records_dir:
        (run / "records").mkdir()
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    code, stdout, stderr = _run(["report", str(run)])
    assert code == 2 and stdout == ""
    assert "no run records" in _one_error_line(stderr)
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before


def test_out_that_is_a_file_is_refused(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    code, stdout, stderr = _run(["--study", "smoke", "--out", str(afile)])
    assert code == 2 and stdout == ""
    assert _one_error_line(stderr) == f"error: --out {afile}: exists and is not a directory"
    code, _, stderr = _run(["--study", "smoke", "--out", str(afile / "sub")])
    assert code == 2 and f"--out {afile / 'sub'}: cannot create the directory" in _one_error_line(stderr)
    assert afile.read_text() == "x"


def _read_only_cmd(directory: Path, argv: list[str]) -> list[str]:
    """``argv`` run with ``directory`` read-only: chmod for a normal user; for root (whom chmod does
    not stop) a private mount namespace with ``directory`` bind-mounted read-only."""
    cli = [sys.executable, "-m", "mps_opt.sweep", *argv]
    if os.geteuid() != 0:
        directory.chmod(0o555)
        return cli
    if shutil.which("unshare") is None:
        pytest.skip("running as root without unshare: cannot make a read-only directory")
    probe = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c",
                            f'mount --bind "{directory}" "{directory}" && '
                            f'mount -o remount,bind,ro "{directory}"'], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"running as root and cannot bind-mount read-only: {probe.stderr.decode().strip()}")
    script = 'mount --bind "$1" "$1" && mount -o remount,bind,ro "$1" && shift && exec "$@"'
    return ["unshare", "-m", "--propagation", "private", "sh", "-c", script, "sh", str(directory), *cli]


@pytest.mark.parametrize("case", ["sweep-out", "sweep-parent", "report"])
def test_read_only_directories_are_refused(tiny_dir, tmp_path, case):
    if case == "report":
        target = tmp_path / "run"
        shutil.copytree(tiny_dir, target)
        ro, argv = target, ["report", str(target)]
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        target = ro if case == "sweep-out" else ro / "new" / "out"
        argv = ["--study", "smoke", "--out", str(target)]
    before = sorted(p.relative_to(ro) for p in ro.rglob("*"))
    try:
        res = subprocess.run(_read_only_cmd(ro, argv), capture_output=True, text=True, timeout=120)
    finally:
        ro.chmod(0o755)
    assert res.returncode == 2, res.stderr
    assert str(target) in _one_error_line(res.stderr)
    assert res.stdout == ""
    assert sorted(p.relative_to(ro) for p in ro.rglob("*")) == before


# --------------------------------------------------------------------------- file modes


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_records_and_tables_get_the_umask_mode(tmp_path, umask):
    import pandas as pd

    old = os.umask(umask)
    try:
        assert store_mod._umask() == umask
        store = RunStore(tmp_path)
        record = store.write("abcdef0123456789", {"status": "ok", "metrics": {"m": 1.0}})
        table = store.write_parquet(pd.DataFrame({"a": [1.0]}))
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    expected = 0o666 & ~umask
    assert {p.name: p.stat().st_mode & 0o777 for p in (record, table, plain)} == {
        record.name: expected, table.name: expected, plain.name: expected}


def test_cli_run_dir_files_are_not_private(tiny_dir):
    modes = {p.name: p.stat().st_mode & 0o777 for p in [*_records(tiny_dir)[:1],
                                                          tiny_dir / "results.parquet",
                                                          tiny_dir / "summary.json"]}
    assert len(set(modes.values())) == 1, modes


# --------------------------------------------------------------------------- HealingProcessPool API


def test_healing_pool_cancel_and_shutdown(tmp_path):
    from mps_opt.runs.executors import HealingProcessPool

    pool = HealingProcessPool(1)
    try:
        slow = pool.submit(time.sleep, 0.5)
        queued = pool.submit(pow, 2, 5)
        assert queued.cancel() and queued.cancelled()
        assert pool.submit(pow, 2, 10).result(timeout=60) == 1024
        assert slow.result(timeout=60) is None
    finally:
        pool.shutdown(wait=True)
    with pytest.raises(RuntimeError, match="shutdown"):
        pool.submit(pow, 2, 3)


def test_sigterm_handler_is_restored_after_main(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    code, _, _ = _run(["--study", "smoke", "--workers", "0"])
    assert code == 2 and signal.getsignal(signal.SIGTERM) is before


def test_store_constructor_can_leave_the_disk_alone(tmp_path):
    store = RunStore(tmp_path / "nowhere", create=False)
    assert store.keys() == [] and store.scan(["abcdef0123456789"]) == (set(), [])
    assert store.cleanup_temp() == 0 and not (tmp_path / "nowhere").exists()
    store.write("abcdef0123456789", {"status": "failed", "metrics": {}})
    assert store.keys() == ["abcdef0123456789"]
