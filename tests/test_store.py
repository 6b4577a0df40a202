"""Run store: stable keys, atomic writes, corruption handling, resume after SIGKILL, gather."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fake_runs import REPO_ROOT, SOLVER_VERSION, TESTS_DIR, fake_run, make_designs
from mps_opt.runs import store as store_mod
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import make_executor
from mps_opt.runs.store import CorruptRecordError, RunStore, canonical_json, run_key

CONFIG = {"scene": {"name": "dam_break", "dh": 0.01},
          "source": {"name": "kondo", "beta": 0.1, "gamma": 0.2},
          "run": {"t_end": 1.0, "steps": [1, 2]}}


def _json_files(store: RunStore) -> list[Path]:
    return sorted(store.records_dir.glob("*.json"))


# --------------------------------------------------------------------------- keys


def test_key_shape_and_sensitivity():
    key = run_key(CONFIG, "v1")
    assert len(key) == 16 and int(key, 16) >= 0
    assert run_key(json.loads(json.dumps(CONFIG)), "v1") == key
    reordered = {"run": CONFIG["run"], "source": dict(reversed(CONFIG["source"].items())),
                 "scene": CONFIG["scene"]}
    assert run_key(reordered, "v1") == key  # insertion order does not matter

    variants = []
    for beta in (0.1000000001, 0.10000000000000002, 1e-1 + 1e-18):
        cfg = json.loads(json.dumps(CONFIG))
        cfg["source"]["beta"] = beta
        variants.append(run_key(cfg, "v1"))
    assert variants[0] != key and variants[1] != key
    assert variants[2] == key  # 0.1 + 1e-18 rounds to 0.1 in binary64
    assert run_key(CONFIG, "v2") != key
    nested = json.loads(json.dumps(CONFIG))
    nested["run"]["steps"] = [2, 1]
    assert run_key(nested, "v1") != key
    as_int = json.loads(json.dumps(CONFIG))
    as_int["run"]["t_end"] = 1
    assert run_key(as_int, "v1") != key  # 1 and 1.0 are different configs


def test_canonical_json_floats_and_numpy():
    assert canonical_json({"b": 0.1, "a": [1, 2.5]}) == '{"a":[1,2.5],"b":0.1}'
    assert canonical_json({"x": np.float64(0.1), "n": np.int64(3), "v": np.array([1.5, 2.0])}) \
        == canonical_json({"x": 0.1, "n": 3, "v": [1.5, 2.0]})
    with pytest.raises(TypeError):
        canonical_json({1: "int key"})
    with pytest.raises(TypeError):
        canonical_json({"x": object()})


def test_key_stable_across_processes():
    code = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(REPO_ROOT)!r})
        from mps_opt.runs.store import run_key
        print(run_key(json.loads(sys.argv[1]), "v1"))
    """)
    keys = set()
    for seed in ("1", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", code, json.dumps(CONFIG)], env=env,
                             capture_output=True, text=True, check=True)
        keys.add(out.stdout.strip())
    assert keys == {run_key(CONFIG, "v1")}


# --------------------------------------------------------------------------- atomic writes


def test_atomic_write_uses_hidden_temp(tmp_path, monkeypatch):
    store = RunStore(tmp_path / "sweep")
    seen = {}
    real_replace = os.replace

    def spy_replace(src, dst):
        src = Path(src)
        seen["src"], seen["dst"] = src, Path(dst)
        seen["visible"] = [p.name for p in _json_files(store)]
        seen["temp_content"] = json.loads(src.read_text())
        return real_replace(src, dst)

    monkeypatch.setattr(store_mod.os, "replace", spy_replace)
    record = {"status": "ok", "reason": None, "metrics": {"m": 1.5}, "timings": {}}
    path = store.write("abcdef0123456789", record)

    src = seen["src"]
    assert src.parent == store.records_dir
    assert src.name.startswith(".") and not src.name.endswith(".json")
    assert seen["visible"] == []  # the temp file is not picked up by *.json globs
    assert seen["temp_content"] == record  # fully written before the rename
    assert path == seen["dst"] == store.path("abcdef0123456789")
    assert [p.name for p in store.records_dir.iterdir()] == ["abcdef0123456789.json"]
    assert store.read("abcdef0123456789") == record
    assert store.read("0000000000000000") is None


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    store = RunStore(tmp_path)

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(store_mod.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        store.write("abcdef0123456789", {"status": "ok"})
    assert list(store.records_dir.iterdir()) == []


def test_cleanup_temp_and_key_validation(tmp_path):
    store = RunStore(tmp_path)
    (store.records_dir / ".abcdef0123456789.json.tmp-999-xyz").write_text('{"stat')
    (tmp_path / ".results.parquet.tmp-999-abc").write_bytes(b"PAR1")
    store.write("abcdef0123456789", {"status": "ok"})
    assert store.cleanup_temp() == 2
    assert sorted(p.name for p in store.records_dir.iterdir()) == ["abcdef0123456789.json"]
    assert store.keys() == ["abcdef0123456789"]
    for bad in ("../evil", ".hidden", "a/b", ""):
        with pytest.raises(ValueError):
            store.path(bad)


def test_truncated_record_is_corrupt_and_recomputed(tmp_path):
    store = RunStore(tmp_path)
    designs = make_designs([0.2, 0.5], [0.1, 0.3])
    with make_executor("serial", 1) as ex:
        first = run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                            progress=False)
    assert first["runs_computed"] == 4
    keys = [run_key(d["run_config"], SOLVER_VERSION) for d in designs]
    good = store.read(keys[0])

    text = store.path(keys[0]).read_text()
    store.path(keys[0]).write_text(text[: len(text) // 2])  # killed mid-write, non-atomically
    store.path(keys[1]).write_text(json.dumps({"metrics": {}}))  # no status
    with pytest.raises(CorruptRecordError):
        store.read(keys[0])

    present, corrupt = store.scan(keys)
    assert present == set(keys[2:])
    assert sorted(k for k, _ in corrupt) == sorted(keys[:2])
    assert "JSON" in dict(corrupt)[keys[0]] and "status" in dict(corrupt)[keys[1]]
    assert sorted(p.name for p in store.corrupt_dir.iterdir()) == sorted(
        f"{k}.json.bad" for k in keys[:2])
    assert not store.path(keys[0]).exists()

    # corrupt again (scan already moved them aside, so write fresh broken files)
    store.path(keys[0]).write_text(text[: len(text) // 3])
    with make_executor("serial", 1) as ex:
        second = run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                             progress=False)
    assert second == {"runs_total": 4, "runs_reused": 2, "runs_computed": 2, "runs_diverged": 0,
                      "runs_failed": 0, "corrupt_recomputed": 1, "runs_lost": 0}
    assert store.read(keys[0])["metrics"] == good["metrics"]


# --------------------------------------------------------------------------- resume after kill

_SWEEP_SCRIPT = """
import sys
sys.path[:0] = [{tests!r}, {root!r}]
from fake_runs import SOLVER_VERSION, fake_run, make_designs
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import make_executor
from mps_opt.runs.store import RunStore

if __name__ == "__main__":
    designs = make_designs({betas!r}, {gammas!r}, sleep=0.3, call_log=sys.argv[2])
    with make_executor("process", 2) as ex:
        run_designs(designs, RunStore(sys.argv[1]), fake_run, ex,
                    solver_version=SOLVER_VERSION, progress="lines")
"""


def test_resume_after_sigkill(tmp_path):
    betas, gammas = [0.1, 0.4, 0.7, 1.0], [0.2, 0.5, 0.9]  # 12 runs, 2 diverge (beta + gamma > 1.5)
    root, call_log = tmp_path / "sweep", tmp_path / "calls.log"
    script = tmp_path / "sweep_script.py"
    script.write_text(_SWEEP_SCRIPT.format(tests=str(TESTS_DIR), root=str(REPO_ROOT),
                                           betas=betas, gammas=gammas))
    proc = subprocess.Popen([sys.executable, str(script), str(root), str(call_log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    store_dir = root / "records"
    deadline = time.monotonic() + 60
    try:
        while True:
            n = len(list(store_dir.glob("*.json"))) if store_dir.exists() else 0
            if n >= 3:
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                out, err = proc.communicate()
                pytest.fail(f"sweep subprocess ended/stalled before 3 records: {err.decode()}")
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGKILL)  # driver and its worker processes
    finally:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL

    store = RunStore(root)
    before = {p.stem: p.stat().st_mtime_ns for p in store.records_dir.glob("*.json")}
    n_before = len(before)
    assert 3 <= n_before < 12, "kill came too late to test resuming"
    calls_before = call_log.read_text().split()

    designs = make_designs(betas, gammas, sleep=0.3, call_log=str(call_log))
    with make_executor("process", 2) as ex:
        summary = run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                              progress=False)
    assert summary["runs_total"] == 12
    assert summary["runs_reused"] == n_before
    assert summary["runs_computed"] == 12 - n_before
    assert summary["runs_lost"] == 0 and summary["runs_failed"] == 0
    assert summary["runs_diverged"] == 2  # over the whole study, reused + computed

    after = {p.stem: p.stat().st_mtime_ns for p in store.records_dir.glob("*.json")}
    assert len(after) == 12
    assert all(after[k] == before[k] for k in before)  # existing records untouched
    # no temp files left behind by the killed run
    assert [p.name for p in store.records_dir.iterdir() if p.name.startswith(".")] == []

    key_of_case = {d["run_config"]["run"]["case"]: run_key(d["run_config"], SOLVER_VERSION)
                   for d in designs}
    new_calls = call_log.read_text().split()[len(calls_before):]
    recomputed = {key_of_case[int(c)] for c in new_calls}
    assert len(new_calls) == 12 - n_before  # each missing run exactly once
    assert recomputed == set(after) - set(before)  # and none of the stored ones


# --------------------------------------------------------------------------- gather


def test_gather_and_parquet_roundtrip(tmp_path):
    store = RunStore(tmp_path)
    designs = make_designs([0.2, 0.9], [0.3, 0.8], raise_for=(0.2, 0.8))
    with make_executor("serial", 1) as ex:
        summary = run_designs(designs, store, fake_run, ex, solver_version=SOLVER_VERSION,
                              progress=False)
    assert (summary["runs_diverged"], summary["runs_failed"]) == (1, 1)
    extra = make_designs([5.0], [5.0])[0]  # never run -> "missing"
    df = store.gather([*designs, extra], solver_version=SOLVER_VERSION)

    assert len(df) == 5
    assert list(df.columns) == ["beta", "gamma", "dh", "key", "status", "reason", "pressure_rms",
                                "surface_error", "energy_drift", "timings.total_s",
                                "timings.solve_s"]
    assert list(df["status"]) == ["ok", "failed", "ok", "diverged", "missing"]
    assert list(df["key"]) == [run_key(d["run_config"], SOLVER_VERSION)
                               for d in [*designs, extra]]
    ok = df.iloc[0]
    expected = fake_run(designs[0]["run_config"])["metrics"]
    assert ok["pressure_rms"] == expected["pressure_rms"]  # bit-identical, nothing rounded
    assert ok["surface_error"] == expected["surface_error"]
    assert "boom" in df.iloc[1]["reason"] and math.isnan(df.iloc[1]["pressure_rms"])
    div = df.iloc[3]
    assert div["pressure_rms"] == math.inf and math.isnan(div["surface_error"])
    assert div["energy_drift"] == 1e300 * (0.9 + 0.8)  # huge values are not clipped

    path = store.write_parquet(df)
    assert path == tmp_path / "results.parquet"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["records", "results.parquet"]
    pd.testing.assert_frame_equal(pd.read_parquet(path), df)

    # designs that already carry their key need no solver_version
    keyed = [{**d, "key": k} for d, k in zip(designs, df["key"])]
    pd.testing.assert_frame_equal(store.gather(keyed), df.iloc[:4])
    with pytest.raises(ValueError, match="solver_version"):
        store.gather(designs)


def test_gather_rejects_column_clash(tmp_path):
    store = RunStore(tmp_path)
    design = {"run_config": {"a": 1}, "labels": {"pressure_rms": 1.0}}
    store.write(run_key(design["run_config"], "v"), {"status": "ok",
                                                     "metrics": {"pressure_rms": 2.0}})
    with pytest.raises(ValueError, match="pressure_rms"):
        store.gather([design], solver_version="v")
