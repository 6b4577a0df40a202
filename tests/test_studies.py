"""Every shipped study loads, validates and expands (the 3D ones without running); the study schema
refuses unknown keys with a suggestion, a missing or wrong schema, and axis keys in [study.set]."""

from __future__ import annotations

import tomllib

import pytest

from mps_opt import SOLVER_VERSION
from mps_opt.runs.store import run_key
from mps_opt.study.robust import is_robust, load_robust
from mps_opt.sweep.campaign import is_campaign
from mps_opt.scenes import SCENES
from mps_opt.study.definition import (
    StudyError, available_studies, expand, load_study, parse_study, resolution_key, study_to_dict,
)

PAPER_LEVELS = [0.1, 0.19, 0.28, 0.37, 0.46, 0.55, 0.64, 0.73, 0.82, 0.91, 1.0]


def test_shipped_studies():
    assert {"paper", "quick", "smoke", "paper-3d", "check-2d-vs-3d", "tanaka-gamma",
            "standard-relaxation-compressibility"} <= set(available_studies())


def test_one_and_two_input_studies_of_other_sources():
    tg = load_study("tanaka-gamma")
    assert [(a.key, a.log) for a in tg.axes] == [("source.gamma", True)] and tg.standard == {"gamma": 0.05}
    assert {d["run_config"]["source"]["name"] for d in expand(tg)} == {"tanaka_masunaga"}
    src = load_study("standard-relaxation-compressibility")
    assert [(a.key, a.log) for a in src.axes] == [("source.relaxation", False), ("source.compressibility", True)]
    assert src.axis("compressibility").lo == 1e-11 and src.axis("compressibility").hi == 1e-8
    assert src.standard is None  # alpha = 0, the default, is not on a log axis


@pytest.mark.parametrize("name", [n for n in available_studies() if not is_campaign(n) and not is_robust(n)])
def test_study_loads_expands_and_round_trips(name):
    study = load_study(name)
    assert study.name == name
    designs = expand(study)
    per_resolution = sum(len(study.seeds(i)) for i in range(len(study.points)))  # replicates: several seeds
    assert len(designs) == per_resolution * len(study.dh) * len(study.dims or (None,))
    keys = {run_key(d["run_config"], SOLVER_VERSION) for d in designs}
    assert len(keys) == len(designs)
    for d in designs:
        assert set(d["labels"]) == {*study.inputs, "dh", "dim", *(("replicate",) if study.replicates > 1 else ())}
        for axis in study.axes:
            section, _, field = axis.key.partition(".")
            assert d["run_config"][section][field] == d["labels"][axis.name]
        key = resolution_key(SCENES[study.scene])  # the scene's own resolution parameter (rotating: dD)
        assert d["run_config"]["scene"][key] == d["labels"]["dh"]
    assert parse_study(study_to_dict(study), "round trip") == study


def test_paper_study_is_the_report_design():
    study = load_study("paper")
    assert list(study.levels["beta"]) == PAPER_LEVELS == list(study.levels["gamma"])
    assert study.dh == (0.025, 0.015) and (1.0, 1.0) in study.points
    cfg = expand(study)[0]["run_config"]
    assert cfg["scene"]["dim"] == 2 and cfg["scene"]["height"] == 0.1 and cfg["run"]["end_time"] == 1.0
    assert dict(study.filter) == {"max_velocity": "< 0.5", "gradient_error_pct": "< 0.3",
                                  "compression_ratio": "> 0.9"}


def test_3d_studies_expand_to_3d_configs():
    assert {d["run_config"]["scene"]["dim"] for d in expand(load_study("paper-3d"))} == {3}
    check = expand(load_study("check-2d-vs-3d"))
    assert {d["labels"]["dim"] for d in check} == {2, 3}


def _data(name="smoke"):
    from importlib.resources import files

    return tomllib.loads(files("mps_opt.studies").joinpath(f"{name}.toml").read_text())


def test_unknown_key_refused_with_suggestion():
    data = _data()
    data["study"]["nmae"] = data["study"].pop("name")
    with pytest.raises(StudyError, match="did you mean 'name'"):
        parse_study(data)
    data = _data()
    data["filter"]["max_velocty"] = "< 0.5"
    with pytest.raises(StudyError, match="did you mean 'max_velocity'"):
        parse_study(data)
    data = _data()
    data["surrogat"] = {}
    with pytest.raises(StudyError, match="did you mean 'surrogate'"):
        parse_study(data)


def test_schema_required_and_checked():
    data = _data()
    del data["schema"]
    with pytest.raises(StudyError, match="missing 'schema = 1'"):
        parse_study(data)
    data["schema"] = 2
    with pytest.raises(StudyError, match="not supported"):
        parse_study(data)


def test_bad_values_refused():
    data = _data()
    data["study"]["set"]["scene.dh"] = 0.05
    with pytest.raises(StudyError, match="study axis"):
        parse_study(data)
    data = _data()
    data["study"]["set"]["run.end_tme"] = 0.05
    with pytest.raises(StudyError, match="did you mean 'run.end_time'"):
        parse_study(data)
    data = _data()
    data["study"]["levels"]["beta"] = [0.0, 0.5]
    with pytest.raises(StudyError, match="levels.beta"):
        parse_study(data)
    data = _data()
    data["filter"]["max_velocity"] = "<= 0.5"
    with pytest.raises(StudyError, match="filter"):
        parse_study(data)


def test_keys_do_not_depend_on_int_or_float_spelling():
    a, b = _data(), _data()
    a["study"]["set"]["run.end_time"] = 1
    b["study"]["set"]["run.end_time"] = 1.0
    ka = [run_key(d["run_config"], SOLVER_VERSION) for d in expand(parse_study(a))]
    kb = [run_key(d["run_config"], SOLVER_VERSION) for d in expand(parse_study(b))]
    assert ka == kb


def test_overrides_merge_and_validate():
    study = load_study("smoke").with_overrides({"run.end_time": 0.1})
    assert expand(study)[0]["run_config"]["run"]["end_time"] == 0.1
    with pytest.raises(StudyError, match="did you mean"):
        load_study("smoke").with_overrides({"solver.tolerence": 1e-6})


@pytest.mark.parametrize("name", [n for n in available_studies() if is_robust(n)])
def test_robust_study_loads_and_its_members_expand(name):
    """A shipped robust study: its members load, share the inputs and ranges, and every member's runs resolve."""
    r = load_robust(name)
    assert r.name == name and len(r.members) >= 2
    for m in r.members:
        assert m.study.inputs == r.inputs and m.study.filter and len(expand(m.study)) > 0
