"""Robust calibration over scenes (kind = "robust"; mps_opt.study.robust, mps_opt.analysis.robust,
mps_opt.sweep.robust_run): bad files are refused naming the field; on analytic surfaces the robust region is exactly
the AND of the members' regions, the optimum the brute-force best score in it, and a member binds exactly when
dropping it moves the optimum; end to end on the fake still-water run the members run as their own studies, a
second run computes nothing and ``report DIR`` gives the same answer."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from fake_runs import _TWO_OBJECTIVES, fake_still_water
from mps_opt.analysis.robust import MemberSurfaces, combine, range_unit
from mps_opt.study.definition import StudyError
from mps_opt.study.robust import is_robust, load_robust

AXES = (SimpleNamespace(name="beta", lo=0.0, hi=1.0, log=False), SimpleNamespace(name="gamma", lo=0.0, hi=1.0, log=False))
NAMES = ("beta", "gamma")
N = 101


class Analytic:
    """A surface with a known mean and a tiny std (linear latent space)."""

    def __init__(self, f):
        self.f = f

    def predict(self, X):
        X = np.atleast_2d(X)
        return self.f(X[:, 0], X[:, 1]), np.full(len(X), 1e-6)

    predict_latent = predict

    def to_latent(self, y):
        return np.asarray(y, dtype=float)


def _grid():
    v = np.linspace(0.0, 1.0, N)
    return tuple(np.meshgrid(v, v))


def _member(label, objective, threshold, score=None):
    surfaces = {"g": Analytic(objective)}
    if score is not None:
        surfaces["s"] = Analytic(score)
    return MemberSurfaces(label=label, surfaces={"r1": surfaces}, stability={"r1": None},
                          thresholds={"g": threshold}, score="s" if score is not None else None)


def score(b, g):
    return (b - 1.0) ** 2 + (g - 1.0) ** 2


DISC = _member("disc", lambda b, g: b * b + g * g, "< 0.5", score)         # own optimum (0.5, 0.5)
STRIP = _member("strip", lambda b, g: b, "< 0.3")                          # beta < 0.3
FLOOR = _member("floor", lambda b, g: g, "> 0.05")                         # cuts the region far from the optimum
ALL = _member("everywhere", lambda b, g: 0.0 * b, "< 1.0")                 # constrains nothing
FAR = _member("far", lambda b, g: b, "> 0.8")                              # disjoint from the strip


def test_the_robust_region_is_the_and_of_the_members_and_its_optimum_the_best_score_in_it():
    grid = _grid()
    B, G = grid
    res = combine([DISC, STRIP, FLOOR, ALL], grid, "disc", NAMES, AXES)
    truth = (B * B + G * G < 0.5) & (B < 0.3) & (G > 0.05)
    assert np.array_equal(res.region, truth)
    s = np.where(truth, score(B, G), np.inf)
    i = np.unravel_index(np.argmin(s), s.shape)
    o = res.optimum
    assert o["feasible"] and (o["beta"], o["gamma"]) == pytest.approx((B[i], G[i]))
    assert o["beta"] == pytest.approx(0.29) and o["gamma"] == pytest.approx(0.64)  # sqrt(0.5 - 0.29^2) = 0.6395
    m = res.members
    own = m["disc"]["own_optimum"]  # the disc alone: its best grid node next to (0.5, 0.5)
    assert score(own["beta"], own["gamma"]) == pytest.approx(np.min(score(B, G)[B * B + G * G < 0.5]))
    assert m["disc"]["distance_to_own"] == pytest.approx(np.hypot(own["beta"] - 0.29, own["gamma"] - 0.64))
    assert m["disc"]["binds"] and m["strip"]["binds"]  # without either the optimum moves
    assert not m["floor"]["binds"] and m["floor"]["cuts_region"]
    assert not m["everywhere"]["binds"] and not m["everywhere"]["cuts_region"] and m["everywhere"]["area"] == 1.0
    assert m["strip"]["optimum_without"]["beta"] > 0.45  # back near the disc's own
    assert o["score"] == pytest.approx(score(0.29, 0.64))
    assert o["score_at_own_optimum"] == pytest.approx(score(own["beta"], own["gamma"]))
    assert res.areas["robust"] == pytest.approx(truth.mean())


def test_disjoint_members_give_no_feasible_point():
    res = combine([DISC, STRIP, FAR], _grid(), "disc", NAMES, AXES)
    assert not res.region.any() and not res.optimum["feasible"]
    assert res.members["far"]["binds"] or res.members["strip"]["binds"]


def test_range_unit_maps_log_axes_in_decades():
    axes = (SimpleNamespace(lo=1e-3, hi=1e-1, log=True), SimpleNamespace(lo=2.0, hi=4.0, log=False))
    assert np.allclose(range_unit(axes, np.array([[1e-2, 3.0], [1e-3, 4.0]])), [[0.5, 0.5], [0.0, 1.0]])


# ------------------------------------------------------------------------------------------ study files

MEMBER = """schema = 1
[study]
name = "{name}"
scene = "still_water"
dh = [{dh}]
[study.levels]
beta = [0.1, 0.325, 0.55, 0.775, 1.0]
gamma = [{gammas}]
[study.set]
"scene.height" = 0.1
"run.end_time" = 0.1
[surrogate]
restarts = 0
""" + _TWO_OBJECTIVES.replace("{", "{{").replace("}", "}}") + """[filter]
gradient_error_pct = "< {limit}"
[select]
score = "pressure_std_pct"
rule = "best_score"
grid = 41
[report]
figure_runs = false
[validate]
points = 0
"""
GAMMAS = "0.1, 0.325, 0.55, 0.775, 1.0"
ROBUST = """schema = 1
kind = "robust"
[study]
name = "fake-robust"
description = "two fake still-water scenes"
[[members]]
label = "coarse"
study = "coarse.toml"
[[members]]
label = "fine"
study = "fine.toml"
filter = {{ gradient_error_pct = "< {fine_limit}" }}
[select]
score = "{score}"
grid = 41
"""


def _files(tmp_path, gammas_fine=GAMMAS, score="coarse", fine_limit=0.2, extra=""):
    (tmp_path / "coarse.toml").write_text(MEMBER.format(name="fake-coarse", dh=0.05, gammas=GAMMAS, limit=0.3))
    (tmp_path / "fine.toml").write_text(MEMBER.format(name="fake-fine", dh=0.04, gammas=gammas_fine, limit=0.3))
    path = tmp_path / "robust.toml"
    path.write_text(ROBUST.format(score=score, fine_limit=fine_limit) + extra)
    return path


def test_robust_files_are_refused_naming_the_field(tmp_path):
    path = _files(tmp_path)
    assert is_robust(path) and not is_robust("paper")
    r = load_robust(path)
    assert [m.label for m in r.members] == ["coarse", "fine"] and r.score == "coarse"
    assert dict(r.member("fine").study.filter) == {"gradient_error_pct": "< 0.2"}
    other = tmp_path / "other-ranges"
    other.mkdir()
    with pytest.raises(StudyError, match=r"members\[1\] \(fine\): input gamma .* differs"):
        load_robust(_files(other, gammas_fine="0.2, 0.325, 0.55, 0.775, 1.0"))
    with pytest.raises(StudyError, match=r"select.score = 'nowhere': expected one of the members' labels"):
        load_robust(_files(tmp_path, score="nowhere"))
    with pytest.raises(StudyError, match=r"unknown key\(s\) cost"):
        load_robust(_files(tmp_path, extra="cost = 1\n"))
    text = (tmp_path / "robust.toml").read_text()
    one = text[:text.index("[[members]]\nlabel = \"fine\"")] + "[select]\nscore = \"coarse\"\n"
    (tmp_path / "one.toml").write_text(one)
    with pytest.raises(StudyError, match="at least 2 \\[\\[members\\]\\]"):
        load_robust(tmp_path / "one.toml")
    (tmp_path / "bad.toml").write_text(text.replace('gradient_error_pct = "< 0.2"', 'speed = "< 0.2"'))
    with pytest.raises(StudyError, match=r"members\[1\].filter: speed not among the member's surface objectives"):
        load_robust(tmp_path / "bad.toml")


def test_robust_study_end_to_end_on_the_fake_run(tmp_path, monkeypatch):
    """Both members run as their own studies into OUT/<label>; the robust answer meets the tighter fine-member
    threshold as well, a second sweep computes nothing, and report DIR re-combines to the same answer."""
    import mps_opt.report
    import mps_opt.sweep.pipeline as pipeline
    from mps_opt.sweep.cli import main

    monkeypatch.setattr(pipeline, "run_record", fake_still_water)
    rendered = []  # the members' own reports are the design study's (tested there); their figures cost 80 % here
    monkeypatch.setattr(mps_opt.report, "render_report", lambda run_dir, *a: rendered.append(run_dir.name) or [])
    path = _files(tmp_path)
    out = tmp_path / "out"
    with threadpool_limits(limits=1):
        assert main(["--study", str(path), "--out", str(out), "--executor", "serial", "--progress", "off"]) == 0
        first = json.loads((out / "robust_summary.json").read_text())
        assert rendered == ["coarse", "fine"]
        coarse_alone = json.loads((out / "coarse" / "summary.json").read_text())
        assert first["areas"]["robust"] <= min(first["areas"]["coarse"], first["areas"]["fine"])
        assert first["areas"]["fine"] < first["areas"]["coarse"]  # the same scene, finer and a tighter threshold
        assert first["optimum"]["feasible"] and first["runs"] == 50
        assert first["members"]["coarse"]["own_optimum"]["beta"] == pytest.approx(coarse_alone["optimum"]["beta"])
        assert (out / "report" / "fig_robust_region.png").is_file()
        assert "Robust optimum" in (out / "report" / "index.md").read_text()
        assert main(["--study", str(path), "--out", str(out), "--executor", "serial", "--progress", "off"]) == 0
        for label in ("coarse", "fine"):
            assert json.loads((out / label / "summary.json").read_text())["runs_computed"] == 0
        assert main(["report", str(out)]) == 0
    again = json.loads((out / "robust_summary.json").read_text())
    assert again["optimum"] == first["optimum"] and again["members"].keys() == first["members"].keys()


def test_a_poorly_predicted_constraint_is_named_and_an_unfitted_objective_is_not():
    """Only thresholded objectives count, per resolution; Q2 below POOR_Q2 (or NaN) is weak."""
    from mps_opt.sweep.robust_run import _constraint_q2, _weak_constraints

    summary = {"surface_q2": {"dh=0.05": {"front_speed_error_pct": 0.09, "front_error_pct": 0.9, "score": 0.1},
                              "dh=0.025": {"front_speed_error_pct": float("nan"), "front_error_pct": 0.7}}}
    q2 = _constraint_q2(summary, {"front_speed_error_pct": "< 5", "front_error_pct": "< 10"})
    assert set(q2["dh=0.05"]) == {"front_speed_error_pct", "front_error_pct"}
    assert _weak_constraints({"constraint_q2": q2}) == ["dh=0.025 front_speed_error_pct (Q2 nan)",
                                                        "dh=0.05 front_speed_error_pct (Q2 0.09)"]
