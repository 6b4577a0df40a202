"""The study driver end to end on the quick study: records, results.parquet, summary.json, report,
resume (nothing recomputed), `report DIR` without simulating, and bad input refused with exit 2."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from helpers import E2E_STUDY, run_sweep_cli

import mps_opt.run
from mps_opt import SOLVER_VERSION
from mps_opt.runs.store import RunStore, run_key
from mps_opt.study.definition import expand, load_study

METRICS = ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct",
           "pressure_scatter_pct", "probe_mean_error_pct")
TIMINGS = ("wall_s", "run_s", "us_per_particle_step", "steps", "particles", "ppe_iterations_mean", "cpu_time_s")
PNGS = ("fig2_compression_vs_gamma", "fig3_surfaces", "fig4_filter", "fig_p_feasible", "fig_loo",
        "fig5_pressure_profile", "fig6_probe_pressure", "fig_speed_accuracy")


def _designs():
    return expand(load_study(E2E_STUDY))


_run = run_sweep_cli


@pytest.fixture(scope="module")
def rerun(study_run):
    """Second identical sweep and then `report DIR`, after recording the first run's file times."""
    out, _, _ = study_run
    records = {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")}
    figure_records = {p.parent.name: p.stat().st_mtime_ns for p in (out / "figure-runs").glob("*/record.json")}
    code, stdout, _ = _run(["--study", E2E_STUDY, "--out", str(out), "--workers", "2", "--progress", "off"])
    assert code == 0
    second = json.loads((out / "summary.json").read_text())
    return {"records": records, "figure_records": figure_records, "summary": second, "stdout": stdout}


def test_prints_out_dir_first(study_run):
    out, _, stdout = study_run
    first = stdout.splitlines()[0]
    assert str(out.resolve()) in first and E2E_STUDY in first


def test_one_record_per_design(study_run):
    out, _, _ = study_run
    store = RunStore(out)
    designs = _designs()
    keys = [run_key(d["run_config"], SOLVER_VERSION) for d in designs]
    study = load_study(E2E_STUDY)
    expected = len(study.levels["beta"]) * len(study.levels["gamma"]) * len(study.dh)
    assert len(set(keys)) == len(designs) == expected
    from mps_opt.study.holdout import expand_holdout

    held = [run_key(d["run_config"], SOLVER_VERSION) for d in expand_holdout(study)]
    assert held and not set(held) & set(keys)  # the held-out runs are stored too, apart from the design
    assert sorted(store.keys()) == sorted(keys + held)
    for design, key in zip(designs, keys):
        record = store.read(key)
        assert record["status"] in ("ok", "diverged", "failed")
        assert record["solver_version"] == SOLVER_VERSION
        assert record["sweep"]["labels"] == design["labels"]
        assert record["config"]["source"]["beta"] == design["labels"]["beta"]


def test_results_parquet(study_run):
    out, _, _ = study_run
    df = pd.read_parquet(out / "results.parquet")
    designs = _designs()
    assert len(df) == len(designs)
    for col in ("beta", "gamma", "dh", "dim", "key", "status", *METRICS, *(f"timings.{t}" for t in TIMINGS)):
        assert col in df.columns, col
    assert set(df["status"]) <= {"ok", "diverged", "failed"}
    assert list(df["key"]) == [run_key(d["run_config"], SOLVER_VERSION) for d in designs]
    study = load_study(E2E_STUDY)
    assert sorted(set(df["dh"])) == sorted(study.dh) and set(df["dim"]) == {2}
    assert df["dim"].dtype.kind == "i"
    assert df["timings.wall_s"].gt(0).all()
    # process CPU time of the loop: positive, and no more than its wall time on the threads it had
    cpu, wall, threads = df["timings.cpu_time_s"], df["timings.run_s"], df["timings.threads"]
    assert cpu.gt(0).all() and (cpu <= wall * threads * 1.05 + 0.05).all()


def test_summary_fields_and_counts(study_run):
    out, summary, _ = study_run
    n = len(_designs())
    assert summary["runs_total"] == n
    assert summary["runs_reused"] + summary["runs_computed"] == summary["runs_total"]
    assert summary["runs_computed"] == n and summary["runs_missing"] == 0
    assert 0 <= summary["runs_diverged"] <= n
    assert summary["figure_runs"] == {"total": 2, "computed": 2, "reused": 0, "missing": 0}
    opt = summary["optimum"]
    for key in ("beta", "gamma", "feasible", "p_feasible", "metrics"):
        assert key in opt
    labels = {f"dh={dh:g}" for dh in load_study(E2E_STUDY).dh}
    finest = f"dh={min(load_study(E2E_STUDY).dh):g}"
    assert set(opt["metrics"]) == labels
    assert set(opt["metrics"][finest]) == set(load_study(E2E_STUDY).surrogate.objectives)  # the fitted surfaces
    assert set(summary["standard"]) == labels
    assert set(summary["standard"][finest]["metrics"]) >= set(METRICS)
    assert set(summary["surface_q2"]) == labels
    assert set(summary["surface_q2_by_policy"]) == {"clip", "mask"}
    assert set(summary["feasible_area"]) == labels | {"intersection"}
    assert summary["wall_s"] > 0
    if not opt["feasible"]:  # the quick study's thresholds are strict at d/h 0.05: expect the plain statement
        assert "No (beta, gamma) passes all thresholds" in (out / "report" / "index.md").read_text()


def test_report_files(study_run):
    out, _, _ = study_run
    report = out / "report"
    md = (report / "index.md").read_text()
    html = (report / "index.html").read_text()
    for name in PNGS:
        assert (report / f"{name}.png").stat().st_size > 1000, name
        assert f"]({name}.png)" in md
        assert f'src="{name}.png"' in html
    assert "<table>" in html and "Pareto runs" in md
    assert (out / "config.toml").is_file() and (out / "surrogates.pkl").is_file()
    assert load_study(out / "config.toml") == load_study(E2E_STUDY)


def test_rerun_reuses_everything(study_run, rerun):
    out, first, _ = study_run
    second = rerun["summary"]
    assert second["runs_computed"] == 0
    assert second["runs_reused"] == second["runs_total"] == first["runs_total"]
    assert second["figure_runs"]["computed"] == 0 and second["figure_runs"]["reused"] == 2
    assert {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")} == rerun["records"]
    assert second["optimum"]["beta"] == pytest.approx(first["optimum"]["beta"])
    # the resumed study keeps the compute it cost: every design, held-out and figure run, summed
    held = first["holdout_runs"]["runs_total"]
    assert first["compute"]["runs"] == first["runs_total"] + held + 2
    assert second["compute"] == first["compute"]
    records = [json.loads(p.read_text()) for p in (out / "records").glob("*.json")]
    assert first["compute"]["run_s"] >= sum(r["timings"]["wall_s"] for r in records) > second["wall_s"] / 10


def test_report_refilters_with_a_changed_threshold_without_simulating(study_run, rerun, monkeypatch, tmp_path):
    """`report DIR --filter` re-filters the stored surfaces: an impossible threshold empties the feasible set."""
    import shutil

    out, _, _ = study_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    monkeypatch.setattr(mps_opt.run, "simulate", lambda *a, **k: (_ for _ in ()).throw(AssertionError("simulated")))
    loose = ["--filter", "gradient_error_pct=< 1000", "--filter", "max_velocity=< 10",
             "--filter", "compression_ratio=> 0.5"]
    code, stdout, _ = _run(["report", str(copy), *loose])
    assert code == 0, stdout
    summary = json.loads((copy / "summary.json").read_text())
    assert summary["optimum"]["feasible"] is True and summary["runs_computed"] == 0
    code, stdout, _ = _run(["report", str(copy), "--filter", "gradient_error_pct=< 1e-6"])
    assert code == 0, stdout
    summary = json.loads((copy / "summary.json").read_text())
    assert summary["optimum"]["feasible"] is False and "NO feasible point" in stdout


@pytest.mark.parametrize("args,needle", [(["--filter", "max_velocity=<= 0.5"], "filter"),
                                          (["--filter", "speed=< 0.5"], "filter"),
                                          (["--filter", "noequals"], "objective=THRESHOLD")])
def test_bad_filter_override_is_refused(args, needle):
    code, _, stderr = _run(["--study", "smoke", *args])
    assert code == 2 and needle in stderr and len(stderr.strip().splitlines()) == 1


def test_report_command_does_not_simulate(study_run, rerun, monkeypatch):
    out, _, _ = study_run

    def forbidden(*args, **kwargs):
        raise AssertionError("report DIR must not simulate")

    monkeypatch.setattr(mps_opt.run, "simulate", forbidden)
    monkeypatch.setattr(mps_opt.run, "run_record", forbidden)
    before = (out / "report" / "index.md").stat().st_mtime_ns
    code, stdout, _ = _run(["report", str(out)])
    assert code == 0, stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "report" and summary["runs_computed"] == 0
    assert summary["runs_reused"] + summary["runs_computed"] == summary["runs_total"]
    assert summary["figure_runs"]["computed"] == 0
    assert (out / "report" / "index.md").stat().st_mtime_ns > before
    assert {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")} == rerun["records"]
    figure_records = {p.parent.name: p.stat().st_mtime_ns for p in (out / "figure-runs").glob("*/record.json")}
    assert figure_records == rerun["figure_records"]


@pytest.mark.parametrize("argv, needle", [
    (["--study", "papr"], "did you mean 'paper'"),
    (["--study", "smoke", "--set", "run.end_tme=0.1"], "did you mean 'run.end_time'"),
    (["--study", "smoke", "--set", "run.end_time=abc"], "run.end_time"),
    (["--study", "smoke", "--set", "noequals"], "section.key=value"),
    (["--study", "smoke", "--set", "source.beta=0.5"], "study axis"),
    (["--study", "smoke", "--workers", "0"], "--workers"),
    (["--study", "smoke", "--executor", "threads"], "invalid choice"),
    (["--study", "smoke", "--executor", "dask"], "--scheduler"),
    (["--study", "missing/file.toml"], "not found"),
    (["report", "no-such-dir"], "not a study directory"),
])
def test_bad_input_exits_2_with_one_line(argv, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, stdout, stderr = _run(argv)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert needle in lines[0]
    assert stdout == "" and list(tmp_path.iterdir()) == []  # refused before any output or compute


def test_html_matches_markdown_headings(study_run):
    out, _, _ = study_run
    md = (out / "report" / "index.md").read_text()
    html = (out / "report" / "index.html").read_text()
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert headings and all(f"<h2>{h}</h2>" in html for h in headings if "`" not in h)


def test_predict_at_the_optimum_reads_the_summary_back(study_run, rerun):
    """`predict DIR beta=.. gamma=..` on the quick study: the summary's optimum predictions, without simulating."""
    from mps_opt.sweep import predict

    out, _, _ = study_run
    o = json.loads((out / "summary.json").read_text())["optimum"]
    score = load_study(E2E_STUDY).select.score
    got = predict(out, beta=o["beta"], gamma=o["gamma"])
    for res, r in got["resolutions"].items():
        assert r["p_feasible"] == pytest.approx(o["p_feasible_by_resolution"][res], rel=1e-9, abs=1e-12)
        assert r["objectives"][score]["mean"] == pytest.approx(o["metrics"][res][score]["mean"], rel=1e-9)
    code, stdout, _ = _run(["predict", str(out), f"beta={o['beta']!r}", f"gamma={o['gamma']!r}"])
    assert code == 0 and "P(feasible)" in stdout and score in stdout
    for argv, needle in [(["beta=0.5"], "gamma: missing"), (["beta=0.05", "gamma=0.5"], "outside the study's range"),
                         (["beta=0.5", "gamma=0.5", "delta=1"], "delta: not an input")]:
        code, stdout, stderr = _run(["predict", str(out), *argv])
        assert code == 2 and needle in stderr and stdout == ""
