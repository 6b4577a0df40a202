"""Study inputs and designs: any float run-config key is an axis (checked against the scene's config, the
short names beta / gamma kept), log axes and domains, the design registry (grid, lhs, sobol reproducible from
their seed, points), and bad axes refused by name (StudyError; exit 2 from the CLI) before any run."""

from __future__ import annotations

import contextlib
import io
import tomllib

import numpy as np
import pytest

from fake_runs import FAKE_STUDIES
from mps_opt.config import ConfigError, parse_set
from mps_opt.sweep.cli import main
from mps_opt.study.designs import DESIGNS
from mps_opt.study.definition import StudyError, expand, load_study, parse_study, study_to_dict


def _data(name: str = "d3") -> dict:
    return tomllib.loads(FAKE_STUDIES[name])


def _refused(data: dict, needle: str) -> str:
    with pytest.raises(StudyError) as info:
        parse_study(data)
    assert needle in str(info.value), str(info.value)
    return str(info.value)


def test_short_names_are_the_kondo_koshizuka_keys():
    study = load_study("paper")
    assert [(a.key, a.name) for a in study.axes] == [("source.beta", "beta"), ("source.gamma", "gamma")]
    assert all(a.domain == (0.0, 1.0) and not a.log for a in study.axes)  # identity map: the fit is unchanged
    assert study.standard == {"beta": 1.0, "gamma": 1.0} and study.inputs == ("beta", "gamma")
    written = study_to_dict(study)["study"]
    assert list(written["levels"]) == ["beta", "gamma"]


def test_any_float_key_is_an_axis():
    data = _data("d4")
    study = parse_study(data)
    assert study.inputs == ("beta", "gamma", "shifting", "courant")
    assert [a.domain for a in study.axes] == [(0.0, 1.0), (0.0, 1.0), (0.0, 0.5), (0.0, 2.0)]  # field bounds
    for d in expand(study):
        cfg, lab = d["run_config"], d["labels"]
        assert cfg["kernel"]["shifting"] == lab["shifting"] and cfg["run"]["courant"] == lab["courant"]
        assert cfg["source"]["beta"] == lab["beta"] and set(lab) == {*study.inputs, "dh", "dim"}


def test_log_axis_and_its_domain():
    study = parse_study(_data("d3"))
    comp = study.axis("compressibility")
    assert comp.key == "source.compressibility" and comp.log and comp.domain == (1e-11, 1e-8)
    assert comp.unit == "1/Pa" and comp.default is None  # standard's default 0 is outside the log range
    assert study.standard is None
    X = np.array([[0.6, 1e-11, 0.3], [0.6, 1e-8, 0.3], [0.6, 10**-9.5, 0.3]])
    u = study.space.to_unit(X)
    np.testing.assert_allclose(u, [[0.6, 0.0, 0.15], [0.6, 1.0, 0.15], [0.6, 0.5, 0.15]])
    np.testing.assert_allclose(study.space.from_unit(u), X)


def test_explicit_domain():
    data = _data("d3")
    data["study"]["domain"] = {"run.courant": [0.1, 0.5]}
    study = parse_study(data)
    assert study.axis("courant").domain == (0.1, 0.5) and study.axis("courant").domain_given
    assert parse_study(study_to_dict(study)) == study
    data["study"]["domain"] = {"run.courant": [0.2, 0.5]}
    _refused(data, "containing the range")
    data["study"]["domain"] = {"source.compressibility": [1e-12, 1e-7]}
    _refused(data, "a log axis maps its range")


@pytest.mark.parametrize("name", ["d1", "d3", "d4"])
def test_new_studies_round_trip(name):
    study = parse_study(_data(name))
    assert parse_study(study_to_dict(study)) == study


@pytest.mark.parametrize("kind", ["lhs", "sobol"])
def test_sampled_designs_are_reproducible_from_their_seed(kind):
    data = _data("d3")
    data["study"]["design"] = kind
    data["study"]["design_size"] = 16
    a, b = parse_study(data), parse_study(data)
    assert a.points == b.points and len(a.points) == 16 and len(set(a.points)) == 16
    data["study"]["seed"] = 99
    assert parse_study(data).points != a.points
    for axis, column in zip(a.axes, np.array(a.points).T):
        assert column.min() >= axis.lo and column.max() <= axis.hi
    if kind == "lhs":  # one point per stratum of every axis (in range coordinates, log10 on the log axis)
        u = a.space.to_unit(np.array(a.points))
        lo = a.space.to_unit(np.array([[ax.lo for ax in a.axes]]))
        hi = a.space.to_unit(np.array([[ax.hi for ax in a.axes]]))
        for col in ((u - lo) / (hi - lo)).T:
            assert sorted(np.minimum((col * 16).astype(int), 15)) == list(range(16))


def test_design_registry_and_its_keys():
    assert set(DESIGNS) >= {"grid", "lhs", "sobol", "points"}
    data = _data("d3")
    data["study"]["design"] = "lhc"
    _refused(data, "did you mean 'lhs'")
    data = _data("d3")
    del data["study"]["design_size"]
    _refused(data, "study.design_size: missing")
    data = _data("d1")
    data["study"]["ranges"] = {"gamma": [0.01, 1.0]}
    _refused(data, "study.ranges: not used by design 'grid'")
    data = _data("d1")
    data["study"]["seed"] = 3
    _refused(data, "study.seed: only sampled designs")
    data = _data("d3")
    data["study"]["ranges"]["kernel.shifting"] = [0.0, 0.1]
    data["study"]["ranges"]["kernel.re_laplacian"] = [2.1, 4.1]
    _refused(data, "5 axes; a study varies 1 to 4 inputs")


@pytest.mark.parametrize("edit, needle", [
    (lambda s: s["ranges"].update({"kernel.re_laplacan": [2.0, 3.0]}), "did you mean 'kernel.re_laplacian'"),
    (lambda s: s["ranges"].update({"re_laplacian": [2.0, 3.0]}), "did you mean 'kernel.re_laplacian'"),
    (lambda s: s["ranges"].update({"source.beta": [0.2, 0.5]}), "not a parameter of source term 'standard'"),
    (lambda s: s["ranges"].update({"source.compressibility": [1e-11, 1e-5]}),
     "1e-05 is out of range; source.compressibility is allowed in [0, 1e-06] 1/Pa"),
    (lambda s: s["ranges"].update({"run.courant": [0.1, 2.5]}), "run.courant is allowed in (0, 2]"),
    (lambda s: s["ranges"].update({"source.compressibility": [0.0, 1e-8]}), "a log axis needs values > 0"),
    (lambda s: s["ranges"].update({"solver.max_iterations": [100, 200]}), "must be a float parameter"),
    (lambda s: s["ranges"].update({"scene.dh": [0.05, 0.1]}), "cannot be a study axis"),
    (lambda s: s["set"].update({"run.courant": 0.2}), "run.courant is a study axis"),
    (lambda s: s["log"].update({"run.courrant": True}), "study.log.run.courrant: not a study axis"),
])
def test_bad_axes_are_refused_by_name(edit, needle):
    data = _data("d3")
    edit(data["study"])
    _refused(data, needle)


def test_a_source_change_revalidates_the_axes():
    study = parse_study(_data("d3"))
    with pytest.raises(StudyError, match="source.relaxation: not a parameter of source term 'kondo_koshizuka'"):
        study.with_overrides({"source.name": "kondo_koshizuka"})
    with pytest.raises(StudyError, match="study axis"):
        study.with_overrides({"source.relaxation": 0.5})
    assert expand(study.with_overrides({"run.end_time": 0.05}))[0]["run_config"]["run"]["end_time"] == 0.05


def test_evaluation_grid_by_number_of_inputs():
    assert [parse_study(_data(n)).select.grid for n in ("d1", "d3", "d4")] == [201, 31, 15]
    data = _data("d4")
    data["select"]["grid"] = 30
    _refused(data, "select.grid = 30: 30^4 evaluation nodes for 4 input(s); allowed 3..22")


def test_parse_set_lives_in_the_config_layer():
    assert parse_set(["run.end_time=0.5", "source.name=standard", "a.b=[1, 2]"]) == {
        "run.end_time": 0.5, "source.name": "standard", "a.b": [1, 2]}
    with pytest.raises(ConfigError, match="expected section.key=value"):
        parse_set(["noequals"])


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("old, new, needle", [
    ('"run.courant" = [0.1, 0.5]', '"run.courant" = [0.1, 5.0]', "run.courant is allowed in (0, 2]"),
    ('"run.courant" = [0.1, 0.5]', '"run.courrant" = [0.1, 0.5]', "did you mean 'run.courant'"),
    ('"source.compressibility" = [1e-11, 1e-8]', '"source.compressibility" = [0.0, 1e-8]', "log axis"),
])
def test_cli_refuses_bad_axes_before_any_run(old, new, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = FAKE_STUDIES["d3"]
    assert old in text
    study = tmp_path / "bad.toml"
    study.write_text(text.replace(old, new))
    code, stdout, stderr = _run(["--study", str(study), "--out", str(tmp_path / "out")])
    lines = stderr.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], stderr
    assert stdout == "" and not (tmp_path / "out").exists()
    code, _, stderr = _run(["--study", str(tmp_path / "bad.toml"), "--set", "source.relaxation=0.5"])
    assert code == 2
