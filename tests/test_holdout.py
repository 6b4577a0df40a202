"""Held-out validation: the held-out design, and the noise-aware GP's predictive band against a known
function with known noise (it must cover new observations at its nominal rate)."""
import tomllib
from importlib.resources import files

import numpy as np
import pandas as pd
import pytest

from mps_opt.analysis.holdout import holdout_check
from mps_opt.analysis.rows import Resolution
from mps_opt.analysis.surrogate import SurfaceSpec, fit_surface
from mps_opt.space import InputSpace
from mps_opt.study.definition import StudyError, load_study, parse_study
from mps_opt.study.holdout import expand_holdout, holdout_points


def _truth(X):
    return 1.0 + np.sin(3.0 * X[:, 0]) + (X[:, 1] - 0.4) ** 2


@pytest.mark.parametrize("replicated", [False, True])
def test_noise_aware_gp_covers_new_noisy_runs_at_its_nominal_rate(replicated):
    """y = f(x) + N(0, 0.1^2), 60 fitted runs (or 20 points x 3 replicates); 400 new runs elsewhere: the 95 %
    predictive band (GP mean ± 1.96 sd, the fitted white noise included) holds 95 % of them. Binomial
    3-sigma band for n = 400 is ±3.3 %, widened to 0.90-0.99 for the fitted (not known) hyperparameters."""
    rng = np.random.default_rng(5)
    space = InputSpace(("a", "b"), (0.0, 0.0), (1.0, 1.0), (False, False))
    X = rng.uniform(0, 1, (20, 2)).repeat(3, axis=0) if replicated else rng.uniform(0, 1, (60, 2))
    s = fit_surface(X, _truth(X) + rng.normal(0, 0.1, len(X)), SurfaceSpec("y"), n_restarts=3, space=space)
    Xn = rng.uniform(0, 1, (400, 2))
    yn = _truth(Xn) + rng.normal(0, 0.1, 400)
    mu, sd = s.predict_latent(Xn)
    cover = np.mean(np.abs(yn - mu) <= 1.96 * sd)
    assert 0.90 <= cover <= 0.99, cover
    assert 0.5 <= np.sqrt(s.noise_level) * s.y_scale / 0.1 <= 2.0  # the noise it learnt is the noise there is


def test_holdout_check_counts_and_pools():
    rng = np.random.default_rng(1)
    space = InputSpace(("beta", "gamma"), (0.0, 0.0), (1.0, 1.0), (False, False))
    X = rng.uniform(0, 1, (40, 2))
    s = fit_surface(X, _truth(X) + rng.normal(0, 0.05, 40), SurfaceSpec("m"), n_restarts=2, space=space)
    Xh = rng.uniform(0, 1, (30, 2))
    held = pd.DataFrame({"beta": Xh[:, 0], "gamma": Xh[:, 1], "dh": 0.1, "dim": 2, "status": "ok",
                         "m": _truth(Xh) + rng.normal(0, 0.05, 30)})
    held.loc[0, "status"] = "diverged"
    res = Resolution("dh=0.1", 2, 0.1)
    out = holdout_check(held, [res], {"dh=0.1": {"m": s}}, ("beta", "gamma"))
    assert out["runs"] == 30 and out["ok"] == 29 and out["pooled"]["n"] == 29
    assert out["pooled"]["coverage"] >= 0.85 and out["pooled"]["meets_goal"]
    assert out["objectives"]["m"]["rmse"] < 0.15


def _smoke(validate=None, **study):
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"].update(study)
    if validate is not None:
        data["validate"] = validate
    return parse_study(data, "test")


def test_holdout_points_are_seeded_off_design_and_inside_the_ranges():
    s = _smoke({"points": 6, "seed": 3})
    pts = holdout_points(s)
    assert len(pts) == 6 and pts == holdout_points(_smoke({"points": 6, "seed": 3}))
    assert pts != holdout_points(_smoke({"points": 6, "seed": 4}))
    assert not set(pts) & set(s.points)
    assert all(a.lo <= v <= a.hi for p in pts for v, a in zip(p, s.axes))
    designs = expand_holdout(s)
    assert len(designs) == 6 * len(s.dh) and all(d["labels"]["holdout"] == 1 for d in designs)
    assert holdout_points(_smoke({"points": 0})) == ()
    with pytest.raises(StudyError, match="validate.points"):
        _smoke({"points": -1})


def test_every_shipped_surface_study_holds_out_enough_points_to_judge_coverage():
    """>= 60 pooled predictions (points x resolutions x thresholded objectives), so a calibrated model is not
    failed by chance; smoke is a plumbing study and exempt."""
    for name in ("paper", "paper-replicated", "quick", "tanaka-gamma", "standard-relaxation-compressibility"):
        s = load_study(name)
        n = len(holdout_points(s)) * len(s.dh) * len(s.surrogate.objectives)
        assert n >= 60, (name, n)
