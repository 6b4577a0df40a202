"""The adaptive design (mps_opt.analysis.adaptive) on synthetic problems with a known feasible region and optimum,
its replay after a kill, its stop rule and budget, its settings refused by name, and a study with
``design = "adaptive"`` end to end through run_study on the fake still-water run (rerun: nothing computed;
``report DIR``: the same points replayed from the records).

Figures measured when these bars were set (2 cores): the circle problem, with the default initial design (4
corners + 4 edge midpoints + 10 Sobol' points), stops converged after 22 evaluations (18 initial + 2 batches of
2) with IoU 0.997 against the true disc on the 101 x 101 grid and the predicted optimum 0.02 from the analytic
one (one grid step: the nearest feasible grid node); the bars (IoU >= 0.97, <= 30 evaluations, distance <= 0.05)
leave room for other BLAS / scikit-learn builds, which round differently. The edge band (feasible only for
x0 > 0.93, x1 < 0.3): Sobol'-only stops converged after 14 points, none feasible, IoU 0 (seeds 0 and 3; on the
other six of seeds 0-7 its batches reached the edge, IoU 0.63-0.88); the corners and edge midpoints find it
with IoU 0.85 at seeds 0 and 3 (0.75-0.97 over seeds 0-7) within 30 points.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import tomllib

import numpy as np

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
from mps_opt.study.adaptive_settings import AdaptiveSettings, initial_count, parse_adaptive
from mps_opt.study.designs import DESIGNS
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
"""The two-input defaults: 4 corners + 4 edge midpoints + 10 Sobol' points first."""
INITIAL = initial_count(SETTINGS, 2)


def observe(problem, points):
    return [Observation(p, "r", "ok", problem(p)) for p in points]


def run_design(problem, settings=SETTINGS, criteria=CRITERIA, axes=AXES):
    """Every decision of the design on ``problem`` (uninterrupted, one memo) and the observations."""
    observed = observe(problem, initial_design(axes, settings, criteria.seed))
    steps, memo = [], {}
    while True:
        step = next_points(axes, settings, criteria, observed, memo)
        steps.append(step)
        if not step.points:
            return steps, observed
        observed += observe(problem, step.points)


def iou_of(axes, criteria, observed, truth):
    """IoU of the fitted feasible region (the analysis' feasible_mask on the 101 x 101 grid) with ``truth``
    (a function of the grid's coordinate arrays)."""
    fit = _fit(axes, criteria, _table(observed, criteria.resolutions))
    grid = _grid(axes, 101)
    found, true = feasible_mask(fit.surfaces["r"], criteria.thresholds, grid), truth(*grid)
    return (found & true).sum() / (found | true).sum()


@pytest.fixture(scope="module")
def circle_run():
    return run_design(circle)


def test_learns_the_disc_and_its_constrained_optimum(circle_run):
    steps, observed = circle_run
    n = len({o.point for o in observed})
    assert n <= 30 and steps[-1].stop.startswith("converged")
    iou = iou_of(AXES, CRITERIA, observed, lambda x0, x1: x0 ** 2 + x1 ** 2 - 0.5 < 0)
    assert iou >= 0.97, iou
    assert math.dist(steps[-1].optimum, OPTIMUM) <= 0.05, steps[-1].optimum


def test_batches_are_new_distinct_points_with_alternating_terms(circle_run):
    steps, _ = circle_run
    seen = set(initial_design(AXES, SETTINGS, 0))
    assert len(seen) == INITIAL == 18
    for step in steps[:-1]:
        assert len(step.points) == 2 and not seen & set(step.points) and len(set(step.points)) == 2
        assert step.terms == ("boundary", "optimum") and all(v > 0 for v in step.acquisition)
        seen |= set(step.points)


def test_a_restart_replays_the_same_next_points(circle_run):
    """Killed after k batches: a fresh call (no memo) on the stored observations picks the uninterrupted batch."""
    steps, observed = circle_run
    for k in (1, 2):
        n = INITIAL + k * SETTINGS.batch_size
        stored = [o for o in observed if o.point in {x.point for x in observed[:n]}]
        again = next_points(AXES, SETTINGS, CRITERIA, stored)
        assert again == steps[k]
    assert next_points(AXES, SETTINGS, CRITERIA, observed[:INITIAL]) == steps[0]


def test_the_stop_rule_fires_early_on_an_easy_problem_and_max_runs_caps_a_hard_one(circle_run):
    steps, _ = circle_run
    assert steps[-1].observed < SETTINGS.max_runs and steps[-1].uncertain_share < SETTINGS.uncertain_tolerance
    assert len(steps[-1].optimum_moves) == 2 and max(steps[-1].optimum_moves) < SETTINGS.optimum_tolerance
    capped = AdaptiveSettings(initial_size=10, batch_size=4, max_runs=24)
    hard, observed = run_design(ripples, capped, dataclasses.replace(CRITERIA, restarts=0))
    assert hard[-1].stop.startswith("max_runs") and hard[-1].observed == 24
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
    (feasibility is needed at both), sqrt(0.45 / 2) (1, 1): measured 0.015 away, converged after 30 evaluations
    (18 initial + 6 batches of 2) within a budget of 40."""
    criteria = dataclasses.replace(CRITERIA, resolutions=("coarse", "fine"), objectives={
        "g": ObjectiveSettings(clip=2.0, diverged_value=2.0), "f": ObjectiveSettings(clip=10.0)})
    settings = dataclasses.replace(SETTINGS, max_runs=40)
    observed, memo = [o for p in initial_design(AXES, settings, 0) for o in two_resolutions(p)], {}
    while (step := next_points(AXES, settings, criteria, observed, memo)).points:
        observed += [o for p in step.points for o in two_resolutions(p)]
    assert step.stop.startswith("converged") and step.observed <= 36
    assert math.dist(step.optimum, (math.sqrt(0.225),) * 2) <= 0.06, step.optimum
    mask = dataclasses.replace(criteria, policy="mask", restarts=0)  # diverged runs left out, P(stable) multiplies
    short = AdaptiveSettings(initial_size=10, batch_size=2, max_runs=22)
    observed = [o for p in initial_design(AXES, short, 0) for o in two_resolutions(p)]
    first = next_points(AXES, short, mask, observed)
    assert len(first.points) == 2 and first.terms == ("boundary", "optimum") and first.note is None


def test_observations_must_cover_every_resolution():
    two = dataclasses.replace(CRITERIA, resolutions=("a", "b"))
    obs = [Observation(p, "a", "ok", circle(p)) for p in initial_design(AXES, SETTINGS, 0)]
    with pytest.raises(ValueError, match="no observation at b"):
        next_points(AXES, SETTINGS, two, obs)
    with pytest.raises(ValueError, match="initial design has 18"):
        next_points(AXES, SETTINGS, CRITERIA, observe(circle, initial_design(AXES, SETTINGS, 0)[:5]))
    with pytest.raises(ValueError, match="study.adaptive.max_runs = 16: below the initial design's 18 points"):
        next_points(AXES, dataclasses.replace(SETTINGS, max_runs=16), CRITERIA,
                    observe(circle, initial_design(AXES, SETTINGS, 0)))


def test_terms_match_their_definitions():
    mu, sigma, t = 0.3, 0.7, 0.5
    eff = quad(lambda g: max(2 * sigma - abs(t - g), 0.0) * norm.pdf(g, mu, sigma), -10, 10, points=[t])[0]
    assert float(expected_feasibility(mu, sigma, t)) == pytest.approx(eff, rel=1e-6)
    ei = quad(lambda y: max(t - y, 0.0) * norm.pdf(y, mu, sigma), -10, 10, points=[t])[0]
    assert float(expected_improvement(mu, sigma, t)) == pytest.approx(ei, rel=1e-6)


# --------------------------------------------------------------------------- the initial design's boundary


def test_the_default_two_input_start_is_the_corners_and_edge_midpoints_then_sobol():
    """4 corners (the ranges' ends) and 4 edge midpoints (on the log axis the geometric mean of its ends), then
    the ``sobol`` design's initial_size points: 18 in all, in that order."""
    axes = (Axis("beta", "beta", 0.1, 1.0, log=True), Axis("x1", "x1", -1.0, 1.0, domain=(-1.0, 1.0)))
    settings = parse_adaptive({}, 2)
    points = initial_design(axes, settings, 3)
    assert settings.initial_boundary == "corners_edges" and len(points) == initial_count(settings, 2) == 18
    assert set(points[:4]) == {(0.1, -1.0), (0.1, 1.0), (1.0, -1.0), (1.0, 1.0)}
    geometric = math.sqrt(0.1 * 1.0)
    edges = sorted([(0.1, 0.0), (1.0, 0.0), (geometric, -1.0), (geometric, 1.0)])
    np.testing.assert_allclose(sorted(points[4:8]), edges, rtol=1e-6, atol=0)
    assert points[8:] == DESIGNS["sobol"].build(axes, 10, 3, None)
    three = AXES + (Axis("x2", "x2", 2.0, 5.0, domain=(2.0, 5.0)),)
    corners = initial_design(three, parse_adaptive({}, 3), 3)
    assert set(corners[:8]) == set(itertools.product((-1.0, 1.0), (-1.0, 1.0), (2.0, 5.0))) and len(corners) == 22
    assert initial_design(AXES, parse_adaptive({"initial_boundary": "none"}, 2), 3) == \
        DESIGNS["sobol"].build(AXES, 10, 3, None)


def test_the_stop_rule_reads_the_mean_surfaces_so_a_noisy_objective_can_converge():
    """The disc with run-to-run scatter on its constraint (g + 0.1 u, u the sine hash in [-0.5, 0.5): std
    0.1 / sqrt(12) = 0.029): P(a new run meets g < 0) stays uncertain over the band |g| < 1.645 x 0.029 round the
    circle whatever the runs (analytic share 2 pi r x 2 x 0.0475 / |grad g| / 4 = 0.075 at r = sqrt(0.5)), so a
    stop rule on it never fires below that; the rule reads P(the mean surface meets it) instead, which the runs
    settle. At tolerance 0.05 the design stops converged within 40 points (measured 30), with the disc (IoU >=
    0.95, measured 0.978) and the optimum (within 0.05, measured 0.02); on its last fit the run-level share is
    still above the tolerance (measured 0.093) and the mean-surface share below it."""
    from mps_opt.analysis.select import p_feasible

    def noisy_circle(p):
        return {"g": p[0] ** 2 + p[1] ** 2 - 0.5 + 0.1 * _scatter(p), "f": (p[0] - 1.0) ** 2 + (p[1] - 1.0) ** 2}

    settings = dataclasses.replace(SETTINGS, max_runs=40, uncertain_tolerance=0.05)
    steps, observed = run_design(noisy_circle, settings)
    last = steps[-1]
    assert last.stop.startswith("converged") and last.observed <= 40, last.stop
    assert iou_of(AXES, CRITERIA, observed, lambda x0, x1: x0**2 + x1**2 <= 0.5) >= 0.95
    assert math.dist(last.optimum, OPTIMUM) <= 0.05, last.optimum
    fit = _fit(AXES, CRITERIA, _table(observed, CRITERIA.resolutions))
    grid = _grid(AXES, 101)

    def share(noise):
        p = p_feasible(fit.surfaces["r"], CRITERIA.thresholds, grid, noise=noise)
        return float(np.mean((p > 0.05) & (p < 0.95)))

    assert share(noise=True) > settings.uncertain_tolerance > share(noise=False)


UNIT = (Axis("x0", "x0", 0.0, 1.0), Axis("x1", "x1", 0.0, 1.0))


def _scatter(p):
    """Deterministic pseudo-noise in [-0.5, 0.5) (a sine hash of the point): the scatter of short runs."""
    v = math.sin(12.9898 * p[0] + 78.233 * p[1]) * 43758.5453
    return v - math.floor(v) - 0.5


def edge_band(p):
    """Feasible (a < 0, b < 0) only in the band x0 > 0.93, x1 < 0.3 on the square's edge, optimum its corner (1, 0),
    as the real kernel's grid found (beta = 1, gamma ~ 0.1): inside, a rises towards x0 = 1 with scatter, so no
    interior point hints at the band, where a steps below 0 (a super-Gaussian step, zero at x0 = 0.93)."""
    step = 1.0 - 2.0 * math.exp(-math.log(2.0) * ((1.0 - p[0]) / 0.07) ** 8)
    return {"a": (0.3 + 2.0 * p[0]) * step + 0.3 * _scatter(p), "b": p[1] - 0.3,
            "f": (1.0 - p[0]) ** 2 + p[1] ** 2}


EDGE_CRITERIA = Criteria(parse_thresholds({"a": "< 0", "b": "< 0"}), "f",
                         {k: ObjectiveSettings() for k in "abf"}, ("r",), restarts=2, grid=101)


@pytest.mark.parametrize("seed", [0, 3])
def test_corners_and_edge_midpoints_find_a_feasible_band_on_the_edge(seed):
    """Seeds where Sobol'-only misses the band (on 6 of seeds 0-7 its batches stumble on it): it stops converged
    on 14 points, none feasible, IoU 0 (bar <= 0.1); the corners_edges start finds it, IoU 0.85 (bar >= 0.7),
    and the optimum (1, 0), within 30 points."""
    criteria = dataclasses.replace(EDGE_CRITERIA, seed=seed)
    found = {}
    for boundary in ("none", "corners_edges"):
        settings = dataclasses.replace(SETTINGS, initial_boundary=boundary)
        steps, observed = run_design(edge_band, settings, criteria, UNIT)
        feasible = [o for o in observed if o.metrics["a"] < 0 and o.metrics["b"] < 0]
        iou = iou_of(UNIT, criteria, observed, lambda x0, x1: (x0 > 0.93) & (x1 < 0.3))
        found[boundary] = (iou, len(feasible), steps[-1])
    iou, n_feasible, last = found["none"]
    assert iou <= 0.1 and n_feasible == 0 and last.stop.startswith("converged"), found["none"]
    iou, n_feasible, last = found["corners_edges"]
    assert iou >= 0.7 and n_feasible > 0 and last.observed <= 30, found["corners_edges"]
    assert math.dist(last.optimum, (1.0, 0.0)) <= 0.05, last.optimum


@pytest.mark.parametrize("seed", [1, 2, 4, 5, 6, 7])
def test_corners_and_edge_midpoints_find_the_edge_band_at_every_seed(seed):
    """Not only at the seeds above: the corners_edges start finds the band at each of seeds 0-7 (IoU 0.75-0.97
    measured; bar >= 0.7 within 30 points)."""
    criteria = dataclasses.replace(EDGE_CRITERIA, seed=seed)
    settings = dataclasses.replace(SETTINGS, initial_boundary="corners_edges")
    steps, observed = run_design(edge_band, settings, criteria, UNIT)
    iou = iou_of(UNIT, criteria, observed, lambda x0, x1: (x0 > 0.93) & (x1 < 0.3))
    assert iou >= 0.7 and steps[-1].observed <= 30, (iou, steps[-1])


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize("raw,needle", [
    ({"batch_size": 0}, "study.adaptive.batch_size = 0: expected a whole number in 1..64"),
    ({"initial_size": 2}, "study.adaptive.initial_size = 2: expected a whole number in 3..1016"),  # 1024 - 8
    ({"max_runs": 17}, "study.adaptive.max_runs = 17: expected a whole number in 18..1024"),
    ({"initial_boundary": "none", "max_runs": 8}, "study.adaptive.max_runs = 8: expected a whole number in 10..1024"),
    ({"initial_boundary": "edges"},
     "study.adaptive.initial_boundary = 'edges': allowed one of none, corners, corners_edges"),
    ({"initial_boundary": 4}, "study.adaptive.initial_boundary = 4: expected a string"),
    ({"uncertain_tolerance": 1.5}, "study.adaptive.uncertain_tolerance = 1.5: allowed in (0, 1)"),
    ({"optimum_tolerance": 0}, "study.adaptive.optimum_tolerance = 0.0: allowed in (0, 1)"),
    ({"optimum_tolerance": "small"}, "study.adaptive.optimum_tolerance = 'small': expected a finite number"),
    ({"max_run": 20}, "study.adaptive.max_run: unknown key; did you mean 'max_runs'?"),
])
def test_bad_settings_are_refused_naming_the_field_and_range(raw, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        parse_adaptive(raw, 2)


@pytest.mark.parametrize("kind,n_inputs", [("corners", 5), ("corners_edges", 4)])
def test_a_boundary_start_is_refused_for_too_many_inputs(kind, n_inputs):
    needle = (f"study.adaptive.initial_boundary = '{kind}': the study has {n_inputs} inputs; allowed 'corners' "
              "for at most 4 inputs, 'corners_edges' for at most 3 inputs, 'none' for any")
    with pytest.raises(StudyError, match=re.escape(needle)):
        parse_adaptive({"initial_boundary": kind}, n_inputs)
    with pytest.raises(StudyError, match=re.escape(needle)):  # and in the design, for settings built directly
        initial_count(AdaptiveSettings(initial_size=10, initial_boundary=kind, max_runs=100), n_inputs)
    with pytest.raises(StudyError, match=re.escape("study.adaptive.initial_boundary = 'edge': allowed one of")):
        AdaptiveSettings(initial_boundary="edge")


def test_defaults_follow_the_number_of_inputs():
    assert parse_adaptive({}, 2) == AdaptiveSettings(initial_size=10, batch_size=2, max_runs=30)
    assert parse_adaptive({}, 3) == AdaptiveSettings(initial_size=14, initial_boundary="corners", batch_size=2,
                                                     max_runs=45)
    assert parse_adaptive({}, 5) == AdaptiveSettings(initial_size=22, initial_boundary="none", max_runs=75)
    assert [initial_count(parse_adaptive({}, d), d) for d in (1, 2, 3, 4)] == [9, 18, 22, 18]
    assert parse_adaptive({"initial_size": 20}, 2).max_runs == 30 and \
        parse_adaptive({"initial_size": 25}, 2).max_runs == 33  # the whole initial design


def _paper_adaptive() -> dict:
    from importlib.resources import files

    return tomllib.loads(files("mps_opt.studies").joinpath("paper-adaptive.toml").read_text())


@pytest.mark.parametrize("edit,needle", [
    (lambda s: s.update(design_size=16), "study.design_size: design 'adaptive' sizes itself"),
    (lambda s: s.update(replicates=3) or s["set"].pop("run.seed"),  # the seed is per run under replicates
     "study.replicates: design 'adaptive' runs one realisation per point"),
    (lambda s: s.update(design="sobol", design_size=16), "study.adaptive: only sequential designs (adaptive)"),
    (lambda s: s["adaptive"].update(max_runs=5), "study.adaptive.max_runs = 5: expected a whole number in 18..1024"),
    (lambda s: s["adaptive"].update(initial_boundary="corner"),
     "study.adaptive.initial_boundary = 'corner': allowed one of none, corners, corners_edges"),
])
def test_bad_adaptive_studies_are_refused(edit, needle):
    data = _paper_adaptive()
    edit(data["study"])
    with pytest.raises(StudyError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        parse_study(data)


def test_shipped_paper_adaptive_is_the_seeded_paper_study_with_an_adaptive_design():
    """paper-adaptive: the paper study's square and resolutions with paper-seeded's thresholds, score and runs
    (every run jittered with seed 1: the grid it is measured against, point for point), an adaptive design instead
    of the grid."""
    paper, seeded, adaptive = load_study("paper"), load_study("paper-seeded"), load_study("paper-adaptive")
    assert adaptive.design == "adaptive" and adaptive.adaptive.max_runs == 30 and adaptive.dh == paper.dh
    assert seeded.dh == paper.dh and adaptive.set["run.seed"] == 1
    assert [(a.key, a.lo, a.hi) for a in adaptive.axes] == [(a.key, a.lo, a.hi) for a in paper.axes]
    assert (adaptive.filter, adaptive.select.score, adaptive.select.rule, adaptive.set, adaptive.surrogate) == \
        (seeded.filter, seeded.select.score, seeded.select.rule, seeded.set, seeded.surrogate)
    assert len(expand(adaptive)) == 18 * len(paper.dh)  # 4 corners + 4 edge midpoints + 10 Sobol' points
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
initial_size = 6
batch_size = 2
max_runs = 20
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
    initial = initial_count(fake_adaptive.adaptive, 2)  # the default start: 4 corners + 4 edge midpoints + 6
    assert initial == 14 and len(whole.study.points) > initial + 2
    assert resumed.counts["runs_computed"] == len(whole.study.points) - initial - 2  # initial + 1st batch kept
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
    n, initial = history["points_run"], initial_count(fake_adaptive.adaptive, 2)
    assert initial < n <= 20 and history["runs_used"] == n and history["stop"] == history["steps"][-1]["stop"]
    assert len(history["initial_points"]) == initial and history["settings"]["initial_boundary"] == "corners_edges"
    added = [p for s in history["steps"] for p in s["points"]]
    assert len(added) == n - initial and all(len(s["acquisition"]) == len(s["points"]) for s in history["steps"])
    assert first["runs_total"] == n and first["runs_computed"] == n and first["design"]["points"] == n
    assert first["holdout_runs"]["runs_total"] == 3
    second = run_study(fake_adaptive, opts)
    assert second["runs_computed"] == 0 and second["runs_reused"] == n and second["adaptive"] == history
    assert second["holdout_runs"]["runs_computed"] == 0
    replay = report_study(out)
    assert replay["adaptive"] == history and replay["optimum"] == first["optimum"] and replay["runs_total"] == n
