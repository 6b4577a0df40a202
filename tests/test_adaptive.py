"""The adaptive design (mps_opt.analysis.adaptive) on synthetic problems with a known feasible region and optimum,
its replay after a kill, its stop rule and budget, its settings refused by name, and a study with
``design = "adaptive"`` end to end through run_study on the fake still-water run (rerun: nothing computed;
``report DIR``: the same points replayed from the records).

Figures measured when these bars were set (2 cores): the circle problem stops converged after 16 evaluations
(10 initial + 3 batches of 2) with IoU 0.996 against the true disc on the 101 x 101 grid and the predicted
optimum 0.02 from the analytic one (one grid step: the nearest feasible grid node); the bars (IoU >= 0.97,
<= 30 evaluations, distance <= 0.05) leave room for other BLAS / scikit-learn builds, which round differently.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import pytest
from scipy.integrate import quad
from scipy.stats import norm
from threadpoolctl import threadpool_limits

from fake_runs import _TWO_OBJECTIVES, fake_still_water
from mps_opt import SOLVER_VERSION
from mps_opt.analysis.select import feasible_mask
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import SerialExecutor
from mps_opt.runs.store import RunStore
from mps_opt.analysis.adaptive import (
    Criteria, Observation, _fit, _grid, _table, expected_feasibility, expected_improvement, initial_design,
    next_points,
)
from mps_opt.study.adaptive_settings import AdaptiveSettings, parse_adaptive
from mps_opt.study.axes import Axis
from mps_opt.study.criteria import parse_thresholds
from mps_opt.study.definition import StudyError, expand, load_study, parse_study, study_to_dict
from mps_opt.study.settings import ObjectiveSettings
from mps_opt.sweep.adaptive_run import drive

AXES = (Axis("x0", "x0", -1.0, 1.0, domain=(-1.0, 1.0)), Axis("x1", "x1", -1.0, 1.0, domain=(-1.0, 1.0)))
OPTIMUM = (0.5, 0.5)
"""argmin of (x0 - 1)^2 + (x1 - 1)^2 on the disc x0^2 + x1^2 <= 0.5: the disc's point towards (1, 1)."""


def circle(p):
    return {"g": p[0] ** 2 + p[1] ** 2 - 0.5, "f": (p[0] - 1.0) ** 2 + (p[1] - 1.0) ** 2}


def ripples(p):
    """A constraint with many small feasible islands: no 16-point design learns its boundary."""
    return {"g": math.sin(7 * p[0]) * math.cos(7 * p[1]), "f": (p[0] - 0.3) ** 2 + p[1] ** 2}


CRITERIA = Criteria(parse_thresholds({"g": "< 0"}), "f", {"g": ObjectiveSettings(), "f": ObjectiveSettings()},
                    ("r",), restarts=2, grid=101, seed=0)
SETTINGS = AdaptiveSettings(initial_size=10, batch_size=2, max_runs=30)


def observe(problem, points):
    return [Observation(p, "r", "ok", problem(p)) for p in points]


def run_design(problem, settings=SETTINGS, criteria=CRITERIA):
    """Every decision of the design on ``problem`` (uninterrupted, one memo) and the observations."""
    observed = observe(problem, initial_design(AXES, settings, criteria.seed))
    steps, memo = [], {}
    while True:
        step = next_points(AXES, settings, criteria, observed, memo)
        steps.append(step)
        if not step.points:
            return steps, observed
        observed += observe(problem, step.points)


@pytest.fixture(scope="module")
def circle_run():
    return run_design(circle)


def test_learns_the_disc_and_its_constrained_optimum(circle_run):
    steps, observed = circle_run
    n = len({o.point for o in observed})
    assert n <= 30 and steps[-1].stop.startswith("converged")
    fit = _fit(AXES, CRITERIA, _table(observed, ("r",)))
    grid = _grid(AXES, 101)
    found = feasible_mask(fit.surfaces["r"], CRITERIA.thresholds, grid)
    truth = grid[0] ** 2 + grid[1] ** 2 - 0.5 < 0
    iou = (found & truth).sum() / (found | truth).sum()
    assert iou >= 0.97, iou
    assert math.dist(steps[-1].optimum, OPTIMUM) <= 0.05, steps[-1].optimum


def test_batches_are_new_distinct_points_with_alternating_terms(circle_run):
    steps, _ = circle_run
    seen = set(initial_design(AXES, SETTINGS, 0))
    for step in steps[:-1]:
        assert len(step.points) == 2 and not seen & set(step.points) and len(set(step.points)) == 2
        assert step.terms == ("boundary", "optimum") and all(v > 0 for v in step.acquisition)
        seen |= set(step.points)


def test_a_restart_replays_the_same_next_points(circle_run):
    """Killed after k batches: a fresh call (no memo) on the stored observations picks the uninterrupted batch."""
    steps, observed = circle_run
    for k in (1, 2):
        n = SETTINGS.initial_size + k * SETTINGS.batch_size
        stored = [o for o in observed if o.point in {x.point for x in observed[:n]}]
        again = next_points(AXES, SETTINGS, CRITERIA, stored)
        assert again == steps[k]
    assert next_points(AXES, SETTINGS, CRITERIA, observed[:10]) == steps[0]


def test_the_stop_rule_fires_early_on_an_easy_problem_and_max_runs_caps_a_hard_one(circle_run):
    steps, _ = circle_run
    assert steps[-1].observed < SETTINGS.max_runs and steps[-1].uncertain_share < SETTINGS.uncertain_tolerance
    assert len(steps[-1].optimum_moves) == 2 and max(steps[-1].optimum_moves) < SETTINGS.optimum_tolerance
    capped = AdaptiveSettings(initial_size=10, batch_size=4, max_runs=16)
    hard, observed = run_design(ripples, capped, dataclasses.replace(CRITERIA, restarts=0))
    assert hard[-1].stop.startswith("max_runs") and hard[-1].observed == 16
    assert [len(s.points) for s in hard] == [4, 2, 0]  # the last batch cut to the budget
    assert hard[-1].uncertain_share > capped.uncertain_tolerance


def two_resolutions(p):
    """The circle at a fine and a coarse resolution (coarse: the tighter disc x0^2 + x1^2 < 0.45), diverged in
    the corner x0 + x1 > 1.2 (no metrics)."""
    out = []
    for res, shift in (("coarse", 0.05), ("fine", 0.0)):
        if p[0] + p[1] > 1.2:
            out.append(Observation(p, res, "diverged", {}))
        else:
            m = circle(p)
            out.append(Observation(p, res, "ok", {**m, "g": m["g"] + shift}))
    return out


def test_feasible_at_every_resolution_with_diverged_runs():
    """Clip policy: diverged runs take g's diverged_value (infeasible); the optimum is the coarse disc's
    (feasibility is needed at both), sqrt(0.45 / 2) (1, 1): measured 0.035 away after 24 evaluations."""
    criteria = dataclasses.replace(CRITERIA, resolutions=("coarse", "fine"), objectives={
        "g": ObjectiveSettings(clip=2.0, diverged_value=2.0), "f": ObjectiveSettings(clip=10.0)})
    observed, memo = [o for p in initial_design(AXES, SETTINGS, 0) for o in two_resolutions(p)], {}
    while (step := next_points(AXES, SETTINGS, criteria, observed, memo)).points:
        observed += [o for p in step.points for o in two_resolutions(p)]
    assert step.stop.startswith("converged") and step.observed <= 30
    assert math.dist(step.optimum, (math.sqrt(0.225),) * 2) <= 0.06, step.optimum
    mask = dataclasses.replace(criteria, policy="mask", restarts=0)  # diverged runs left out, P(stable) multiplies
    short = AdaptiveSettings(initial_size=10, batch_size=2, max_runs=14)
    observed = [o for p in initial_design(AXES, short, 0) for o in two_resolutions(p)]
    first = next_points(AXES, short, mask, observed)
    assert len(first.points) == 2 and first.terms == ("boundary", "optimum") and first.note is None


def test_observations_must_cover_every_resolution():
    two = dataclasses.replace(CRITERIA, resolutions=("a", "b"))
    obs = [Observation(p, "a", "ok", circle(p)) for p in initial_design(AXES, SETTINGS, 0)]
    with pytest.raises(ValueError, match="no observation at b"):
        next_points(AXES, SETTINGS, two, obs)
    with pytest.raises(ValueError, match="initial design has 10"):
        next_points(AXES, SETTINGS, CRITERIA, observe(circle, initial_design(AXES, SETTINGS, 0)[:5]))


def test_terms_match_their_definitions():
    mu, sigma, t = 0.3, 0.7, 0.5
    eff = quad(lambda g: max(2 * sigma - abs(t - g), 0.0) * norm.pdf(g, mu, sigma), -10, 10, points=[t])[0]
    assert float(expected_feasibility(mu, sigma, t)) == pytest.approx(eff, rel=1e-6)
    ei = quad(lambda y: max(t - y, 0.0) * norm.pdf(y, mu, sigma), -10, 10, points=[t])[0]
    assert float(expected_improvement(mu, sigma, t)) == pytest.approx(ei, rel=1e-6)


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize("raw,needle", [
    ({"batch_size": 0}, "study.adaptive.batch_size = 0: expected a whole number in 1..64"),
    ({"initial_size": 2}, "study.adaptive.initial_size = 2: expected a whole number in 3..1024"),
    ({"max_runs": 8}, "study.adaptive.max_runs = 8: expected a whole number in 10..1024"),
    ({"uncertain_tolerance": 1.5}, "study.adaptive.uncertain_tolerance = 1.5: allowed in (0, 1)"),
    ({"optimum_tolerance": 0}, "study.adaptive.optimum_tolerance = 0.0: allowed in (0, 1)"),
    ({"optimum_tolerance": "small"}, "study.adaptive.optimum_tolerance = 'small': expected a finite number"),
    ({"max_run": 20}, "study.adaptive.max_run: unknown key; did you mean 'max_runs'?"),
])
def test_bad_settings_are_refused_naming_the_field_and_range(raw, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        parse_adaptive(raw, 2)


def test_defaults_follow_the_number_of_inputs():
    assert parse_adaptive({}, 2) == AdaptiveSettings(initial_size=10, batch_size=2, max_runs=30)
    assert parse_adaptive({}, 3) == AdaptiveSettings(initial_size=14, batch_size=2, max_runs=45)


def _paper_adaptive() -> dict:
    from importlib.resources import files

    return tomllib.loads(files("mps_opt.studies").joinpath("paper-adaptive.toml").read_text())


@pytest.mark.parametrize("edit,needle", [
    (lambda s: s.update(design_size=16), "study.design_size: design 'adaptive' sizes itself"),
    (lambda s: s.update(replicates=3), "study.replicates: design 'adaptive' runs one realisation per point"),
    (lambda s: s.update(design="sobol", design_size=16), "study.adaptive: only sequential designs (adaptive)"),
    (lambda s: s["adaptive"].update(max_runs=5), "study.adaptive.max_runs = 5: expected a whole number in 10..1024"),
])
def test_bad_adaptive_studies_are_refused(edit, needle):
    data = _paper_adaptive()
    edit(data["study"])
    with pytest.raises(StudyError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        parse_study(data)


def test_shipped_paper_adaptive_is_the_binding_paper_study_with_an_adaptive_design():
    """paper-adaptive: the paper study's square and resolutions with paper-binding's thresholds, score and runs
    (the grid it is measured against), an adaptive design instead of the replicated grid."""
    paper, binding, adaptive = load_study("paper"), load_study("paper-binding"), load_study("paper-adaptive")
    assert adaptive.design == "adaptive" and adaptive.adaptive.max_runs == 30 and adaptive.dh == paper.dh
    assert [(a.key, a.lo, a.hi) for a in adaptive.axes] == [(a.key, a.lo, a.hi) for a in paper.axes]
    assert (adaptive.filter, adaptive.select.score, adaptive.select.rule, adaptive.set) == \
        (binding.filter, binding.select.score, binding.select.rule, binding.set)
    assert len(expand(adaptive)) == 10 * len(paper.dh)
    assert parse_study(study_to_dict(adaptive), "round trip") == adaptive


# --------------------------------------------------------------------------- studies over the run store

FAKE_ADAPTIVE = """schema = 1
[study]
name = "fake-adaptive"
scene = "still_water"
dh = [0.05]
design = "adaptive"
seed = 1
[study.ranges]
beta = [0.1, 1.0]
gamma = [0.1, 1.0]
[study.adaptive]
initial_size = 8
batch_size = 2
max_runs = 14
[study.set]
"scene.height" = 0.1
"run.end_time" = 0.1
[surrogate]
restarts = 0
""" + _TWO_OBJECTIVES + """[filter]
gradient_error_pct = "< 0.3"
[select]
score = "pressure_std_pct"
rule = "best_score"
[report]
figure_runs = false
[validate]
points = 3
"""


@pytest.fixture(scope="module")
def fake_adaptive(tmp_path_factory):
    path = tmp_path_factory.mktemp("adaptive-study") / "fake-adaptive.toml"
    path.write_text(FAKE_ADAPTIVE)
    return load_study(path)


def _rounds(store: RunStore, kill_after: int | None = None):
    """A run_batch for drive(): the fake still-water runs into ``store``; KeyboardInterrupt after some rounds."""
    done = []

    def run(designs):
        if kill_after is not None and len(done) == kill_after:
            raise KeyboardInterrupt
        done.append(len(designs))
        return run_designs(designs, store, fake_still_water, SerialExecutor(), solver_version=SOLVER_VERSION,
                           progress=False)
    return run


def test_a_killed_study_resumes_on_the_uninterrupted_points(fake_adaptive, tmp_path):
    whole = drive(fake_adaptive, RunStore(tmp_path / "whole"), _rounds(RunStore(tmp_path / "whole")))
    store = RunStore(tmp_path / "killed")
    with pytest.raises(KeyboardInterrupt):
        drive(fake_adaptive, store, _rounds(store, kill_after=2))
    resumed = drive(fake_adaptive, store, _rounds(store))
    assert resumed.study.points == whole.study.points and resumed.steps == whole.steps
    assert resumed.counts["runs_computed"] == len(whole.study.points) - 8 - 2  # initial + first batch were kept
    replayed = drive(fake_adaptive, store)  # no run function: from the records alone
    assert replayed.study.points == whole.study.points and replayed.counts is None


def test_adaptive_study_through_run_study(fake_adaptive, tmp_path, monkeypatch):
    """BLAS on one thread: the analysis' tiny GP fits run 2-3x slower threaded on a loaded 2-core machine."""
    import mps_opt.sweep.pipeline as pipeline
    from mps_opt.sweep.pipeline import SweepOptions, report_study, run_study

    monkeypatch.setattr(pipeline, "run_record", fake_still_water)
    out = tmp_path / "run"
    opts = SweepOptions(out=out, kind="serial", workers=1, progress=False)
    with threadpool_limits(limits=1):
        _check_run_study(fake_adaptive, out, opts, run_study, report_study)


def _check_run_study(fake_adaptive, out, opts, run_study, report_study):
    first = run_study(fake_adaptive, opts)
    history = first["adaptive"]
    n = history["points_run"]
    assert 8 < n <= 14 and history["runs_used"] == n and history["stop"] == history["steps"][-1]["stop"]
    added = [p for s in history["steps"] for p in s["points"]]
    assert len(added) == n - 8 and all(len(s["acquisition"]) == len(s["points"]) for s in history["steps"])
    assert first["runs_total"] == n and first["runs_computed"] == n and first["design"]["points"] == n
    assert first["holdout_runs"]["runs_total"] == 3
    second = run_study(fake_adaptive, opts)
    assert second["runs_computed"] == 0 and second["runs_reused"] == n and second["adaptive"] == history
    assert second["holdout_runs"]["runs_computed"] == 0
    replay = report_study(out)
    assert replay["adaptive"] == history and replay["optimum"] == first["optimum"] and replay["runs_total"] == n
