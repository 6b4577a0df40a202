"""The run CLI's outputs: every output path is checked before any compute (exit 2, one line on stderr), a write
that fails anyway at the end still delivers the record (stdout, one warning line, the run's own exit status),
and the recorded thread count is the one the run used."""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import pytest

from mps_opt import run as run_mod
from mps_opt.io import output_paths
from mps_opt.config import resolve
from mps_opt.run import RunResult, main

TINY = ["--dh", "0.125", "--end-time", "0.01"]
"""Coarsest still water, two steps: the cheapest real run."""

PROBE = ("import sys; from mps_opt.run import main; rc = main(sys.argv[1:]); "
         "print('NUMBA_IMPORTED' if 'numba' in sys.modules else 'NO_NUMBA'); sys.exit(rc)")


def cli(args, scene="still_water", cwd=None, env=None, probe=True):
    """Run the CLI in a fresh interpreter; with probe, stdout ends in NO_NUMBA if numba was never imported."""
    cmd = [sys.executable, "-c", PROBE, scene, *args] if probe else [sys.executable, "-m", "mps_opt.run", scene, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd,
                          env={**os.environ, **(env or {})})


def stderr_lines(p):
    return [line for line in p.stderr.splitlines() if line.strip()]


def assert_refused(p, *words, numba_checked=True):
    """Exit 2, exactly one 'error: ' line naming every word, no traceback, refused before numba was imported
    (numba_checked=False: argparse's own exit, which ends the process before the probe can print)."""
    lines = stderr_lines(p)
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    if numba_checked:
        assert "NO_NUMBA" in p.stdout, "the paths must be checked before numba is imported (before any compute)"


@pytest.fixture
def afile(tmp_path):
    """A regular file: paths under it can be neither created nor written, even by root."""
    f = tmp_path / "somefile"
    f.write_text("x")
    return f


# ----------------------------------------------------------------------------- checked before any compute


def test_json_in_missing_folder_is_refused_before_compute(tmp_path):
    assert_refused(cli([*TINY, "--json", str(tmp_path / "nonexistent" / "dir" / "x.json")]), "--json", "does not exist")


def test_json_under_a_file_is_refused(afile):
    assert_refused(cli([*TINY, "--json", str(afile / "x.json")]), "--json", "not a directory")


def test_json_that_is_a_directory_is_refused(tmp_path):
    assert_refused(cli([*TINY, "--json", str(tmp_path)]), "--json", "is a directory")


def test_out_that_is_a_file_is_refused(afile):
    assert_refused(cli([*TINY, "--out", str(afile)]), "--out", "not a directory")
    assert afile.read_text() == "x"


def test_out_under_a_file_is_refused(afile):
    assert_refused(cli([*TINY, "--out", str(afile / "run")]), "--out", "cannot create")


def test_out_with_an_output_name_taken_by_a_directory_is_refused(tmp_path):
    (tmp_path / "run" / "record.json").mkdir(parents=True)
    assert_refused(cli([*TINY, "--out", str(tmp_path / "run")]), "--out", "record.json")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folders_are_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert_refused(cli([*TINY, "--json", str(ro / "x.json")]), "--json", "cannot write")
        assert_refused(cli([*TINY, "--out", str(ro)]), "--out", "cannot create or write")
        assert_refused(cli([*TINY, "--out", str(ro / "run")]), "--out", "cannot create or write")
    finally:
        ro.chmod(0o700)


def test_unwritable_folders_are_refused_even_as_root(tmp_path, monkeypatch):
    """The read-only branch of the checks, with the write probe failing as it does for a non-root user (root
    writes into a chmod 500 folder, so the test above cannot run as root)."""
    from mps_opt.config import ConfigError

    def denied(folder):
        raise PermissionError(errno.EACCES, "Permission denied", str(folder))

    monkeypatch.setattr(output_paths, "_probe_write", denied)
    with pytest.raises(ConfigError, match=r"^--json .*x\.json: cannot write in folder .*\(Permission denied: "):
        output_paths.check_json_path(str(tmp_path / "x.json"))
    with pytest.raises(ConfigError, match=r"^--out .*: cannot create or write the run directory \(Permission denied"):
        output_paths.check_out_dir(str(tmp_path / "run"))
    output_paths.check_json_path("-")  # stdout needs no check


@pytest.mark.parametrize("args,words", [
    (["--set", "=3"], ["--set '=3': expected section.key=value"]),
    (["--set", "scene.=3"], ["expected section.key=value"]),
    (["--set", ".dh=3"], ["expected section.key=value"]),
    (["--source", "kondo"], ["source.name = 'kondo'", "did you mean 'kondo_koshizuka'"]),
    (["--source", "nonsense"], ["source.name", "allowed one of: khayyer_gotoh_ecs, khayyer_gotoh_hs, kondo_koshizuka, "
                                               "standard, tanaka_masunaga"]),
    (["--dh", "1e-9"], ["scene.dh = 1e-09", "particles", "GB", "run.max_particles = 2e+06"]),
    (["--dim", "3", "--dh", "0.002"], ["scene.dh", "particles", "GB"]),
    (["--set", "run.max_particles=100"], ["scene.dh", "run.max_particles = 100"]),
])
def test_bad_arguments_give_one_line(args, words):
    assert_refused(cli(args), *words)


@pytest.mark.parametrize("args,words", [
    (["--threads"], ["--threads", "expected one argument"]),
    (["--no-such-option"], ["unrecognized arguments", "--help"]),
])
def test_argparse_errors_give_one_line(args, words):
    assert_refused(cli(args, probe=False), *words, numba_checked=False)


def test_unknown_source_on_a_scene_with_source_defaults():
    """dam_break carries source.* defaults; an unknown --source was a KeyError traceback there."""
    assert_refused(cli(["--source", "kondo"], scene="dam_break"), "did you mean 'kondo_koshizuka'")


def test_particle_budget_of_the_rotating_cylinder_names_its_key():
    assert_refused(cli(["--set", "scene.dD=1e-6"], scene="rotating_cylinder"), "scene.dD", "particles")


# ----------------------------------------------------------------------------- runs


def test_threads_records_the_effective_and_the_requested_count():
    p = cli([*TINY, "--threads", "999", "--json", "-"], probe=False, env={"NUMBA_NUM_THREADS": "2"})
    assert p.returncode == 0, p.stderr
    timings = json.loads(p.stdout)["timings"]
    assert timings["threads"] == 2 and timings["threads_requested"] == 999
    warnings = [line for line in stderr_lines(p) if line.startswith("warning: ")]
    assert len(warnings) == 1 and "run.threads = 999" in warnings[0] and "running on 2" in warnings[0]
    assert "Traceback" not in p.stderr


def test_run_writes_json_and_out(tmp_path):
    out, rec = tmp_path / "new" / "run", tmp_path / "rec.json"
    p = cli([*TINY, "--out", str(out), "--json", str(rec)], probe=False)
    assert p.returncode == 0, p.stderr
    assert json.loads(rec.read_text())["status"] == "ok"
    assert json.loads((out / "record.json").read_text())["status"] == "ok"
    assert {f.name for f in out.iterdir()} == {"config.toml", "record.json", "timeseries.csv", "run.pvd", "snapshots"}
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")], "no temporary file left"


def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device", str(args[0]) if args else None)


def test_json_write_failing_at_the_end_puts_the_record_on_stdout(tmp_path, monkeypatch, capsys):
    import mps_opt.io.atomic

    monkeypatch.setattr(mps_opt.io.atomic, "write_atomic", _enospc)
    rc = main(["still_water", *TINY, "--json", str(tmp_path / "x.json")])
    cap = capsys.readouterr()
    assert rc == 0
    record = json.loads(cap.out)
    assert record["status"] == "ok" and record["config"]["scene"]["dh"] == 0.125
    warnings = [line for line in cap.err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 1 and "--json" in warnings[0] and "No space left" in warnings[0]
    assert "record is on stdout" in warnings[0]


def test_run_dir_failing_mid_run_keeps_running_and_delivers(tmp_path, monkeypatch, capsys):
    """Every write into --out fails (e.g. the disk filled up after the check): the run still completes, and the
    record with its time series reaches stdout; the --json file is still written."""
    import mps_opt.io.rundir

    monkeypatch.setattr(mps_opt.io.rundir, "write_atomic", _enospc)
    monkeypatch.setattr(mps_opt.io.rundir, "write_vtu", _enospc)
    rec = tmp_path / "x.json"
    rc = main(["still_water", *TINY, "--out", str(tmp_path / "run"), "--json", str(rec)])
    cap = capsys.readouterr()
    assert rc == 0
    record = json.loads(cap.out)
    assert record["status"] == "ok" and "No space left" in record["info"]["output_error"]
    assert len(record["timeseries"]["t"]) >= 2
    on_disk = json.loads(rec.read_text())
    assert on_disk["info"]["output_error"] == record["info"]["output_error"]
    warnings = [line for line in cap.err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 1 and "--out" in warnings[0]


def test_failed_delivery_keeps_the_runs_exit_status(tmp_path, monkeypatch, capsys):
    """A diverged run whose --json cannot be written: record on stdout, exit 1 (not 2, not a traceback)."""
    import mps_opt.io.atomic

    cfg = resolve("still_water", {"scene.dh": "0.125"})
    fake = RunResult(status="diverged", reason="speed 9 m/s above 10 x U_ref", config=cfg, metrics={"m": 1.0},
                     timings={"steps": 3, "particles": 208, "us_per_particle_step": 1.0, "ppe_iterations_mean": 1.0,
                              "compile_s": 0.0},
                     diverged_at={"step": 3, "time_s": 0.003})
    monkeypatch.setattr(run_mod, "simulate", lambda cfg, out=None: fake)
    monkeypatch.setattr(mps_opt.io.atomic, "write_atomic", _enospc)
    rc = main(["still_water", "--dh", "0.125", "--json", str(tmp_path / "x.json")])
    cap = capsys.readouterr()
    assert rc == 1
    assert json.loads(cap.out)["status"] == "diverged"
    assert sum(line.startswith("warning: ") for line in cap.err.splitlines()) == 1
