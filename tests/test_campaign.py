"""Case studies (kind = "cases"): parsing and refusal of bad files, design expansion, a tiny end-to-end run that
resumes without recomputing, the Pareto front, the oscillation classes and the Courant-limit table."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from mps_opt.sweep.campaign import expand_campaign, load_campaign, parse_campaign
from mps_opt.report.case_studies import classify, pareto_front, stability_report
from mps_opt.study.definition import StudyError

TINY = {
    "schema": 1, "kind": "cases",
    "study": {"name": "tiny", "description": "tiny", "report": "speed_accuracy"},
    "methods": {"standard": {"source.name": "standard"},
                "kk": {"source.beta": 0.64, "source.gamma": 0.15}},
    "groups": [{"name": "sw", "scene": "still_water", "methods": ["standard", "kk"],
                "set": {"run.end_time": 0.03}, "axes": {"scene.dh": [0.125, 0.1]}}],
    "report": {"error": {"sw": "gradient_error_pct"}},
}


def test_shipped_case_studies_parse_and_expand():
    sizes = {name: len(expand_campaign(load_campaign(name))) for name in ("rotating", "speed-accuracy", "stability")}
    assert sizes["rotating"] == 4 * 2 * 2  # Fr x d/D x methods
    assert sizes["stability"] == 8 * 8 * 2 + 2 * 121
    assert sizes["speed-accuracy"] == 7 * (4 + 3 + 3 + 3)


def test_expansion_labels_and_overrides():
    designs = expand_campaign(parse_campaign(TINY))
    assert len(designs) == 4
    d = designs[-1]
    assert d["labels"] == {"group": "sw", "scene": "still_water", "method": "kk", "dh": 0.1, "dim": 2}
    assert d["run_config"]["source"]["beta"] == 0.64 and d["run_config"]["scene"]["dh"] == 0.1


@pytest.mark.parametrize("patch, match", [
    ({"study": {"name": "x", "report": "nope"}}, "study.report"),
    ({"groups": [{"name": "g", "scene": "still_water", "methods": ["missing"]}]}, "missing"),
    ({"groups": [{"name": "g", "scene": "still_water", "methods": ["kk"], "axes": {"scene.dhh": [0.1]}}]},
     "scene.dhh"),
    ({"groups": [{"name": "g", "scene": "still_water", "methods": ["kk"], "axis": {}}]}, "axes"),
    ({"schema": 2}, "schema"),
])
def test_bad_case_study_is_refused_naming_the_key(patch, match):
    with pytest.raises(StudyError, match=match):
        parse_campaign({**TINY, **patch})


def test_tiny_case_study_runs_and_resumes(tmp_path):
    import tomli_w

    path = tmp_path / "tiny.toml"
    path.write_text(tomli_w.dumps(TINY))
    cmd = [sys.executable, "-m", "mps_opt.sweep", "--study", str(path), "--out", str(tmp_path / "out"),
           "--executor", "serial", "--progress", "off"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["runs_total"] == 4 and summary["runs_computed"] == 4
    table = pd.read_csv(tmp_path / "out" / "report" / "speed_accuracy.csv")
    assert set(table["method"]) == {"standard", "kk"} and table["error"].notna().all()
    assert table["pareto"].any()
    again = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["runs_computed"] == 0 and summary["runs_reused"] == 4, again.stdout


def test_pareto_front_keeps_only_undominated_points():
    cost = np.array([1.0, 2.0, 3.0, 2.5, np.nan, 4.0])
    err = np.array([5.0, 3.0, 1.0, 3.5, 0.1, 1.0])
    assert pareto_front(cost, err).tolist() == [True, True, True, False, False, False]


def test_oscillating_class_and_courant_limit(tmp_path):
    df = pd.DataFrame({
        "group": "c", "method": "m", "dh": 0.05, "key": [f"k{i}" for i in range(5)],
        "courant": [0.2, 0.5, 1.0, 1.5, 2.0],
        "status": ["ok", "ok", "ok", "diverged", "ok"],
        "reason": [None, None, None, "speed 9 m/s above 10 x U_ref", None],
        "max_velocity": [0.02, 0.03, 0.3, np.nan, 0.04]})
    assert classify(df, {"max_velocity": 0.1}).tolist() == ["ok", "ok", "oscillating", "diverged", "ok"]

    class Camp:
        name, description, report_options = "s", "", {"oscillating": {"max_velocity": 0.1}}

    out = stability_report(df, Camp(), {}, tmp_path)
    lim = out["courant_limits"][0]
    # 1.0 oscillates: the stable range is the longest run of ok outcomes (0.2-0.5), not the stray ok at 2.0
    assert (lim["stable_courant_min"], lim["stable_courant_max"]) == (0.2, 0.5)
    assert lim["first_failure_above"] == 1.0 and lim["outcomes"] == "0.2:ok 0.5:ok 1:~ 1.5:x 2:ok"
    assert (tmp_path / "report" / "failed_runs.csv").is_file()


def test_method_reads_the_optimum_from_a_study_summary(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"optimum": {"beta": 0.5, "gamma": 0.2}}))
    data = {**TINY, "methods": {"opt": {"from_summary": str(tmp_path / "summary.json")}},
            "groups": [{**TINY["groups"][0], "methods": ["opt"]}]}
    d = expand_campaign(parse_campaign(data))[0]
    assert d["run_config"]["source"] == {"name": "kondo_koshizuka", "beta": 0.5, "gamma": 0.2}
    with pytest.raises(StudyError, match="from_summary"):
        parse_campaign({**data, "methods": {"opt": {"from_summary": str(tmp_path / "missing.json")}}})


def test_method_reads_any_study_optimum_by_its_inputs(tmp_path):
    """A summary of a study over other inputs names their keys and its source term."""
    (tmp_path / "summary.json").write_text(json.dumps({
        "optimum": {"gamma": 0.2}, "inputs": [{"name": "gamma", "key": "source.gamma"}],
        "source_name": "tanaka_masunaga"}))
    data = {**TINY, "methods": {"opt": {"from_summary": str(tmp_path / "summary.json")}},
            "groups": [{**TINY["groups"][0], "methods": ["opt"]}]}
    d = expand_campaign(parse_campaign(data))[0]
    assert d["run_config"]["source"] == {"name": "tanaka_masunaga", "gamma": 0.2}
