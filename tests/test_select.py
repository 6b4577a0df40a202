"""Tests of threshold selection on analytic surfaces with known feasible regions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from mps_opt.analysis.select import (
    Threshold,
    area_fraction,
    choose_optimum,
    feasible_mask,
    intersect,
    interior_distance,
    p_feasible,
    parse_thresholds,
    pareto_front,
)
from mps_opt.analysis.surrogate import SurfaceSpec, fit_surface

pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")

N = 41
H = 1.0 / (N - 1)  # grid spacing


@dataclass(frozen=True)
class Analytic:
    """Stand-in surface: known mean f(beta, gamma) with constant latent std."""

    f: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sigma: float = 0.05
    log: bool = False

    def predict_latent(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = self.f(Xq[:, 0], Xq[:, 1])
        mu = np.log(mean) if self.log else mean
        return mu, np.full(mu.shape, self.sigma)

    def predict(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mu, s = self.predict_latent(Xq)
        return (np.exp(mu), np.exp(mu) * s) if self.log else (mu, s)

    def to_latent(self, y: float) -> np.ndarray:
        return np.log(y) if self.log else np.asarray(y)


@pytest.fixture
def grid() -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.linspace(0.0, 1.0, N), np.linspace(0.0, 1.0, N))


def _setup(shift: float = 0.0) -> tuple[dict, tuple[Threshold, ...]]:
    """f1 = beta + shift < 0.5 and f2 = gamma - shift > 0.3."""
    surfaces = {
        "f1": Analytic(lambda b, g: b + shift),
        "f2": Analytic(lambda b, g: g - shift),
    }
    return surfaces, parse_thresholds({"f1": "< 0.5", "f2": "> 0.3"})


def _away(B: np.ndarray, G: np.ndarray, edges: dict[str, float]) -> np.ndarray:
    """Nodes more than one grid step from the analytic region's edges."""
    return (np.abs(B - edges["beta"]) > H) & (np.abs(G - edges["gamma"]) > H)


def test_parse_thresholds_and_errors() -> None:
    ts = parse_thresholds({"max_velocity": "< 0.5", "compression_ratio": ">0.9", "x": ("<", 2)})
    assert ts == (
        Threshold("max_velocity", "<", 0.5),
        Threshold("compression_ratio", ">", 0.9),
        Threshold("x", "<", 2.0),
    )
    with pytest.raises(ValueError, match="gradient_error_pct"):
        parse_thresholds({"gradient_error_pct": "<= 0.3"})
    with pytest.raises(ValueError, match="pressure_std_pct"):
        parse_thresholds({"pressure_std_pct": "< abc"})
    with pytest.raises(ValueError, match="max_velocity"):
        parse_thresholds({"max_velocity": "0.5"})


def test_feasible_mask_matches_analytic_region(grid) -> None:
    B, G = grid
    surfaces, ts = _setup()
    mask = feasible_mask(surfaces, ts, grid)
    truth = (B < 0.5) & (G > 0.3)
    away = _away(B, G, {"beta": 0.5, "gamma": 0.3})
    np.testing.assert_array_equal(mask[away], truth[away])
    assert abs(area_fraction(mask) - 0.5 * 0.7) < 2 * H


def test_p_feasible_inside_and_outside(grid) -> None:
    B, G = grid
    surfaces, ts = _setup()
    p = p_feasible(surfaces, ts, grid)
    inside = (B < 0.5 - 0.2) & (G > 0.3 + 0.2)
    outside = (B > 0.5 + 0.2) | (G < 0.3 - 0.2)
    assert p[inside].min() > 0.95 and p[outside].max() < 0.05
    # With a stability classifier-like input the probabilities are multiplied.
    half = np.full(B.shape, 0.5)
    np.testing.assert_allclose(p_feasible(surfaces, ts, grid, p_stable=half), 0.5 * p)


def test_p_feasible_log_surface_uses_latent_threshold(grid) -> None:
    B, G = grid
    surfaces = {"v": Analytic(lambda b, g: 0.01 * np.exp(6.0 * b), sigma=0.3, log=True)}
    ts = parse_thresholds({"v": "< 0.5"})
    p = p_feasible(surfaces, ts, grid)
    mask = feasible_mask(surfaces, ts, grid)
    # The mean (median) boundary coincides with P = 1/2 in log space.
    np.testing.assert_array_equal(mask, p > 0.5)
    b_edge = np.log(50.0) / 6.0
    assert p[(B < b_edge - 0.2)].min() > 0.95 and p[(B > b_edge + 0.2)].max() < 0.05


def test_fitted_surfaces_recover_region(grid) -> None:
    B, G = grid
    design = np.meshgrid(np.linspace(0.1, 1, 6), np.linspace(0.1, 1, 6))
    X = np.column_stack([a.ravel() for a in design])
    spec1 = SurfaceSpec("f1", diverged_policy="mask")
    spec2 = SurfaceSpec("f2", diverged_policy="mask")
    surfaces = {
        "f1": fit_surface(X, X[:, 0], spec1, n_restarts=1),
        "f2": fit_surface(X, X[:, 1], spec2, n_restarts=1),
    }
    ts = parse_thresholds({"f1": "< 0.5", "f2": "> 0.3"})
    mask = feasible_mask(surfaces, ts, grid)
    truth = (B < 0.5) & (G > 0.3)
    away = _away(B, G, {"beta": 0.5, "gamma": 0.3})
    np.testing.assert_array_equal(mask[away], truth[away])
    p = p_feasible(surfaces, ts, grid)
    assert p[(B < 0.3) & (G > 0.5)].min() > 0.95 and p[(B > 0.7) | (G < 0.1)].max() < 0.05


def test_intersection_and_optimum_of_shifted_regions(grid) -> None:
    B, G = grid
    masks, probs = {}, {}
    for dh, shift in ((0.025, 0.0), (0.015, 0.1)):
        surfaces, ts = _setup(shift)
        masks[dh] = feasible_mask(surfaces, ts, grid)
        probs[dh] = p_feasible(surfaces, ts, grid)
    inter = intersect(masks)
    overlap = (B < 0.4) & (G > 0.4)  # beta < 0.5 - 0.1, gamma > 0.3 + 0.1
    away = _away(B, G, {"beta": 0.4, "gamma": 0.4})
    np.testing.assert_array_equal(inter[away], overlap[away])

    opt = choose_optimum(grid, probs, masks)
    assert opt["feasible"] is True
    assert opt["beta"] < 0.4 and opt["gamma"] > 0.4
    # Most interior: its distance equals the maximum of the distance transform.
    dist = interior_distance(inter)
    j = np.argmin(np.abs(B[0] - opt["beta"]))
    i = np.argmin(np.abs(G[:, 0] - opt["gamma"]))
    assert dist[i, j] == dist.max() == opt["margin_grid"]
    # Centre of the overlap rectangle [0, 0.4) x (0.4, 1] within a grid step.
    assert abs(opt["beta"] - 0.2) <= H and abs(opt["gamma"] - 0.7) <= H
    assert opt["p_feasible"] == pytest.approx(min(probs[0.025][i, j], probs[0.015][i, j]))


def test_score_breaks_interior_ties(grid) -> None:
    B, G = grid
    surfaces, ts = _setup()
    mask = feasible_mask(surfaces, ts, grid)
    probs = p_feasible(surfaces, ts, grid)
    # Overlap [0, 0.5) x (0.3, 1]: max-distance nodes form a segment along gamma; prefer high gamma.
    opt = choose_optimum(grid, [probs], [mask], score=-G)
    dist = interior_distance(mask)
    tied_gammas = G[np.isclose(dist, dist.max())]
    assert opt["gamma"] == pytest.approx(tied_gammas.max())


def test_empty_intersection_returns_max_min_probability(grid) -> None:
    B, G = grid
    surf = {"f1": Analytic(lambda b, g: b)}
    ta, tb = parse_thresholds({"f1": "< 0.3"}), parse_thresholds({"f1": "> 0.6"})
    masks = {"a": feasible_mask(surf, ta, grid), "b": feasible_mask(surf, tb, grid)}
    probs = {"a": p_feasible(surf, ta, grid), "b": p_feasible(surf, tb, grid)}
    assert not intersect(masks).any() and area_fraction(intersect(masks)) == 0.0
    opt = choose_optimum(grid, probs, masks)
    assert opt["feasible"] is False
    p_min = np.minimum(probs["a"], probs["b"])
    assert opt["p_feasible"] == pytest.approx(p_min.max())
    assert abs(opt["beta"] - 0.45) <= H


def test_pareto_front_on_hand_made_table() -> None:
    df = pd.DataFrame(
        {
            "max_velocity": [1.0, 2.0, 3.0, 0.5, 0.1, 2.0, np.nan],
            "gradient_error_pct": [5.0, 3.0, 4.0, 10.0, 0.1, 3.0, 0.0],
            "status": ["ok", "ok", "ok", "ok", "diverged", "ok", "ok"],
        },
        index=list("abcdefg"),
    )
    front = pareto_front(df, {"max_velocity": "min", "gradient_error_pct": "min"})
    assert front.index.equals(df.index)
    assert front.to_dict() == {
        "a": True, "b": True, "c": False, "d": True, "e": False, "f": True, "g": False,
    }
    df2 = pd.DataFrame(
        {"max_velocity": [0.2, 0.2, 0.3], "compression_ratio": [0.95, 0.90, 0.99], "status": "ok"}
    )
    front2 = pareto_front(df2, {"max_velocity": "min", "compression_ratio": "max"})
    assert front2.tolist() == [True, False, True]
    with pytest.raises(ValueError, match="compression_ratio"):
        pareto_front(df2, {"compression_ratio": "maximise"})


def test_best_score_rule_picks_lowest_score_inside_intersection():
    B, G = np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41), indexing="ij")
    mask = (B < 0.8) & (G > 0.2)
    score = (B - 0.6) ** 2 + (G - 0.1) ** 2          # minimum outside the region, at (0.6, 0.1)
    opt = choose_optimum((B, G), {"a": mask.astype(float)}, {"a": mask}, score=score, rule="best_score")
    assert opt["feasible"] and opt["beta"] == pytest.approx(0.6, abs=0.026) and opt["gamma"] > 0.2
    assert opt["gamma"] == pytest.approx(0.225, abs=0.026)
    with pytest.raises(ValueError, match="rule"):
        choose_optimum((B, G), {"a": mask.astype(float)}, {"a": mask}, score=score, rule="best")
