"""Tests of the Kriging response surfaces: closed-form LOO, Q2, log/clip/mask, bounds, stability."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor

from mps_opt.analysis.surrogate import (
    ConstantStability,
    SurfaceSpec,
    divergence_classifier,
    fit_surface,
)


pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")


def _design(n: int, seed: int) -> np.ndarray:
    """Random points in (0, 1]^2, reproducible."""
    return np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 2))


def _grid_design(k: int) -> np.ndarray:
    """k x k regular design on (0, 1]^2 as in the sweep."""
    b, g = np.meshgrid(np.linspace(0.1, 1.0, k), np.linspace(0.1, 1.0, k))
    return np.column_stack([b.ravel(), g.ravel()])


def test_closed_form_loo_matches_brute_force_refits() -> None:
    X = _design(15, seed=1)
    rng = np.random.default_rng(2)
    y = np.sin(3.0 * X[:, 0]) + X[:, 1] ** 2 + 0.05 * rng.standard_normal(15)
    surf = fit_surface(X, y, SurfaceSpec("f", diverged_policy="mask"), n_restarts=1)
    loo = surf.loo()
    # Brute force: same fixed kernel and the same (full-data) normalization, one point left out.
    yn = (surf.y_fit - surf.y_mean) / surf.y_scale
    res, var = np.empty(15), np.empty(15)
    for i in range(15):
        keep = np.arange(15) != i
        gp = GaussianProcessRegressor(
            kernel=surf.gp.kernel_, optimizer=None, normalize_y=False, alpha=surf.gp.alpha
        ).fit(surf.X_fit[keep], yn[keep])
        mu, sd = gp.predict(surf.X_fit[i : i + 1], return_std=True)
        res[i] = surf.y_fit[i] - (surf.y_mean + surf.y_scale * mu[0])
        # K in the closed form carries the regressor's alpha jitter on its diagonal.
        var[i] = surf.y_scale**2 * (sd[0] ** 2 + surf.gp.alpha)
    np.testing.assert_allclose(loo.residual, res, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(loo.variance, var, rtol=1e-6)
    np.testing.assert_allclose(loo.residual_objective, loo.residual)


def test_loo_objective_units_for_log_surface() -> None:
    X = _design(15, seed=3)
    y = 0.01 * np.exp(4.0 * X[:, 0]) * (1.0 + X[:, 1])
    surf = fit_surface(X, y, SurfaceSpec("v", log=True, diverged_policy="mask"), n_restarts=1)
    loo = surf.loo()
    expected = y - np.exp(np.log(y) - loo.residual)
    np.testing.assert_allclose(loo.residual_objective, expected, rtol=1e-10)


def test_q2_high_for_smooth_function_low_for_noise() -> None:
    X = _design(30, seed=4)
    smooth = 1.0 + 2.0 * X[:, 0] ** 2 + X[:, 1]
    noise = np.random.default_rng(5).standard_normal(30)
    s_smooth = fit_surface(X, smooth, SurfaceSpec("s", diverged_policy="mask"), n_restarts=1)
    s_noise = fit_surface(X, noise, SurfaceSpec("n", diverged_policy="mask"), n_restarts=1)
    assert s_smooth.q2 > 0.99
    assert s_smooth.rmse < 0.05
    assert s_noise.q2 < 0.3


def test_log_surface_predicts_positive_values() -> None:
    X = _grid_design(6)
    y = 1e-3 * 10.0 ** (3.0 * X[:, 0]) * (1.0 + X[:, 1])  # spans three decades
    surf = fit_surface(X, y, SurfaceSpec("max_velocity", log=True), n_restarts=1)
    q = _design(200, seed=6) * 1.2 - 0.1  # includes mild extrapolation
    mean, std = surf.predict(q)
    assert np.all(mean > 0) and np.all(std > 0)
    mu, _ = surf.predict_latent(q)
    np.testing.assert_allclose(mean, np.exp(mu))


def test_clip_and_mask_differ_with_diverged_region_and_mask_ignores_nan() -> None:
    X = _grid_design(6)
    y = 0.1 + X[:, 0]
    y[X[:, 0] > 0.7] = np.nan  # diverged region
    clip = fit_surface(X, y, SurfaceSpec("m", clip=5.0, diverged_policy="clip"), n_restarts=1)
    mask = fit_surface(X, y, SurfaceSpec("m", clip=5.0, diverged_policy="mask"), n_restarts=1)
    assert np.isnan(clip.y_raw).sum() == np.isnan(y).sum()  # raw values kept
    assert clip.y_fit.max() == 5.0 and clip.X_fit.shape[0] == y.size
    assert mask.X_fit.shape[0] == np.isfinite(y).sum() and np.all(np.isfinite(mask.y_fit))
    assert mask.diverged.sum() == np.isnan(y).sum()
    q = np.array([[1.0, 0.55]])  # inside the diverged region, between training rows
    assert clip.predict(q)[0][0] > 3.0
    assert mask.predict(q)[0][0] < clip.predict(q)[0][0] - 1.0


def test_clip_in_log_space() -> None:
    X = _grid_design(5)
    y = 0.01 * np.exp(3.0 * X[:, 0])
    y[X[:, 0] > 0.8] = np.inf
    y[X[:, 0] == 0.775] = 1e9  # huge but finite: capped as well
    surf = fit_surface(X, y, SurfaceSpec("v", log=True, clip=10.0), n_restarts=1)
    capped = X[:, 0] > 0.7
    np.testing.assert_allclose(surf.y_fit[capped], np.log(10.0))
    np.testing.assert_allclose(surf.y_fit[~capped], np.log(y[~capped]))
    assert np.sum(surf.y_raw == 1e9) == 5 and np.all(surf.predict(X)[0] > 0)


def test_clip_policy_without_clip_value_rejects_diverged_runs() -> None:
    X = _grid_design(4)
    y = X[:, 0].copy()
    y[3] = np.nan
    with pytest.raises(ValueError, match="clip=None"):
        fit_surface(X, y, SurfaceSpec("m", diverged_policy="clip"), n_restarts=0)
    with pytest.raises(ValueError, match="diverged_policy"):
        SurfaceSpec("m", diverged_policy="drop")  # type: ignore[arg-type]


def test_bounds_hit_flags_length_scale_of_inactive_input() -> None:
    X = _design(30, seed=7)
    y = np.sin(4.0 * X[:, 0])  # constant along gamma
    surf = fit_surface(X, y, SurfaceSpec("f", diverged_policy="mask"), n_restarts=1)
    assert "length_scale[gamma]" in surf.bounds_hit
    assert "length_scale[beta]" not in surf.bounds_hit
    assert surf.length_scales["gamma"] > surf.length_scales["beta"]


def test_fit_is_deterministic() -> None:
    X = _design(15, seed=8)
    y = X[:, 0] * X[:, 1]
    a = fit_surface(X, y, SurfaceSpec("f"), n_restarts=2, random_state=3)
    b = fit_surface(X, y, SurfaceSpec("f"), n_restarts=2, random_state=3)
    np.testing.assert_array_equal(a.gp.kernel_.theta, b.gp.kernel_.theta)


def test_divergence_classifier_constant_and_gp() -> None:
    X = _grid_design(6)
    q = np.array([[0.2, 0.5], [0.95, 0.5]])
    all_ok = divergence_classifier(X, np.zeros(len(X), bool))
    assert isinstance(all_ok, ConstantStability)
    np.testing.assert_array_equal(all_ok.predict_proba_stable(q), [1.0, 1.0])
    all_bad = divergence_classifier(X, np.ones(len(X), bool))
    np.testing.assert_array_equal(all_bad.predict_proba_stable(q), [0.0, 0.0])
    clf = divergence_classifier(X, X[:, 0] > 0.7, n_restarts=0)
    p = clf.predict_proba_stable(q)
    assert p[0] > 0.7 and p[1] < 0.3


def test_mean_surface_std_leaves_the_run_noise_out_and_replicates_shrink_it() -> None:
    """predict_latent(noise=False) is the std of the mean surface: its variance is the run's (noise=True) minus
    the fitted white-noise variance, exactly; the fitted noise recovers the data's (0.05, within 30 %); and at a
    point run n times the mean's variance is at most noise / n (with fixed hyperparameters the posterior given
    those n runs alone has variance (1/prior + n/noise)^-1 < noise / n, and the other runs only lower it), while
    a new run's std never falls below the noise std."""
    rng = np.random.default_rng(5)
    base = _design(20, seed=4)
    reps = 6
    X = np.repeat(base, reps, axis=0)
    y = X[:, 0] + 0.5 * X[:, 1] ** 2 + 0.05 * rng.standard_normal(len(X))
    surf = fit_surface(X, y, SurfaceSpec("f", diverged_policy="mask"), n_restarts=1)
    noise_var = surf.noise_level * surf.y_scale**2
    assert np.sqrt(noise_var) == pytest.approx(0.05, rel=0.3)
    _, run_std = surf.predict_latent(base)
    _, mean_std = surf.predict_latent(base, noise=False)
    assert np.allclose(mean_std**2, run_std**2 - noise_var, rtol=1e-9, atol=1e-15)
    assert np.all(mean_std**2 <= noise_var / reps * (1 + 1e-6))
    assert np.all(run_std >= np.sqrt(noise_var) * (1 - 1e-9))
