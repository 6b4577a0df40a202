"""Multi-objective threshold selection of study inputs (e.g. beta, gamma) on Kriging response surfaces.

A point is feasible when every objective meets its threshold (e.g. max_velocity < 0.5,
gradient_error_pct < 0.3, compression_ratio > 0.9); robust parameters must be feasible at every
particle resolution. The optimum is the most interior point of the feasible intersection.

A grid is a tuple of d equal-shaped arrays, one per input (as np.meshgrid returns them); d = 1-4.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import Any, Literal, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt
from scipy.stats import norm

from mps_opt.space import default_names
from mps_opt.study.criteria import OPTIMUM_RULES, Threshold, parse_thresholds

Grid = tuple[NDArray[np.float64], ...]
"""One array per input, all of the grid's shape (e.g. np.meshgrid(betas, gammas))."""


class SurfaceLike(Protocol):
    """What selection needs from a surface (mps_opt.analysis.surrogate.Surface satisfies it)."""

    def predict(self, Xq: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

    def predict_latent(self, Xq: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

    def to_latent(self, y: ArrayLike) -> NDArray[np.float64]: ...


class StabilityLike(Protocol):
    """Anything giving P(stable) at query points, e.g. surrogate.divergence_classifier(...)."""

    def predict_proba_stable(self, Xq: ArrayLike) -> NDArray[np.float64]: ...


def _as_thresholds(thresholds: Mapping[str, Any] | Sequence[Threshold]) -> tuple[Threshold, ...]:
    """Accept a mapping (parsed) or an iterable of Threshold."""
    if isinstance(thresholds, Mapping):
        return parse_thresholds(thresholds)
    return tuple(thresholds)


def grid_points(grid: Grid) -> NDArray[np.float64]:
    """Flatten the grid's arrays (one per input) into query points of shape (size, d), C order."""
    arrays = [np.asarray(a, dtype=float) for a in grid]
    if not arrays:
        raise ValueError("grid: no input arrays")
    shapes = {a.shape for a in arrays}
    if len(shapes) != 1:
        raise ValueError(f"grid arrays differ in shape: {' vs '.join(str(a.shape) for a in arrays)}")
    return np.column_stack([a.ravel() for a in arrays])


def _surface_for(surfaces: Mapping[str, SurfaceLike], t: Threshold) -> SurfaceLike:
    """Look up the surface of a threshold's objective with a clear error."""
    if t.objective not in surfaces:
        raise ValueError(f"no surface for thresholded objective {t.objective!r}")
    return surfaces[t.objective]


def feasible_mask(
    surfaces_by_objective: Mapping[str, SurfaceLike],
    thresholds: Mapping[str, Any] | Sequence[Threshold],
    grid: Grid,
) -> NDArray[np.bool_]:
    """Grid points where every surface mean (objective units) meets its threshold."""
    pts = grid_points(grid)
    mask = np.ones(pts.shape[0], dtype=bool)
    for t in _as_thresholds(thresholds):
        mean, _ = _surface_for(surfaces_by_objective, t).predict(pts)
        mask &= t.satisfied(mean)
    return mask.reshape(np.shape(grid[0]))


def _p_threshold(
    surface: SurfaceLike, t: Threshold, pts: NDArray[np.float64], noise: bool = True
) -> NDArray[np.float64]:
    """Phi((t - mu)/sigma) for '<' (survival for '>') in the surface's latent space; noise=False: sigma of the
    mean surface (Surface.predict_latent)."""
    mu, sigma = surface.predict_latent(pts) if noise else surface.predict_latent(pts, noise=False)
    value = float(np.asarray(surface.to_latent(t.value)))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (value - mu) / np.maximum(sigma, np.finfo(float).tiny)
    z = np.where(np.isnan(z), 0.0, z)  # value == mu == +-inf: undecided
    return norm.cdf(z) if t.op == "<" else norm.sf(z)


def p_feasible(
    surfaces_by_objective: Mapping[str, SurfaceLike],
    thresholds: Mapping[str, Any] | Sequence[Threshold],
    grid: Grid,
    p_stable: StabilityLike | ArrayLike | None = None,
    noise: bool = True,
) -> NDArray[np.float64]:
    """P(all thresholds met [and run stable]) on the grid.

    Assumes the objectives' GP posteriors (and the stability classifier) are independent, so the
    joint probability is the product of the marginals Phi((t - mu)/sigma); thresholds of log
    surfaces are transformed to log space so the Gaussian latent posterior is used exactly.
    noise=True: P(a new run there meets them), the fitted run-to-run noise included; noise=False: P(the mean
    surfaces meet them), which more runs settle (the adaptive stop rule's).
    """
    pts = grid_points(grid)
    shape = np.shape(grid[0])
    prob = np.ones(pts.shape[0])
    for t in _as_thresholds(thresholds):
        prob *= _p_threshold(_surface_for(surfaces_by_objective, t), t, pts, noise)
    if p_stable is not None:
        prob *= _stability_on_grid(p_stable, pts, shape).ravel()
    return prob.reshape(shape)


def _stability_on_grid(
    p_stable: StabilityLike | ArrayLike, pts: NDArray[np.float64], shape: tuple[int, ...]
) -> NDArray[np.float64]:
    """P(stable) from a classifier or an array already on the grid."""
    if hasattr(p_stable, "predict_proba_stable"):
        return np.asarray(p_stable.predict_proba_stable(pts), dtype=float).reshape(shape)
    arr = np.asarray(p_stable, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"p_stable array has shape {arr.shape}, grid has {shape}")
    return arr


def _stack(arrays: Mapping[Hashable, ArrayLike] | Sequence[ArrayLike], what: str) -> NDArray[Any]:
    """Stack per-resolution grids into one (n_res, *grid) array, checking shapes."""
    items = list(arrays.values()) if isinstance(arrays, Mapping) else list(arrays)
    if not items:
        raise ValueError(f"{what}: no resolutions given")
    shapes = {np.shape(a) for a in items}
    if len(shapes) != 1:
        raise ValueError(f"{what}: grids differ in shape {sorted(shapes)}")
    return np.stack([np.asarray(a) for a in items])


def intersect(
    masks_by_resolution: Mapping[Hashable, ArrayLike] | Sequence[ArrayLike],
) -> NDArray[np.bool_]:
    """Points feasible at every resolution (logical AND of the masks)."""
    return np.logical_and.reduce(_stack(masks_by_resolution, "masks").astype(bool), axis=0)


def area_fraction(mask: ArrayLike) -> float:
    """Fraction of grid nodes that are True (area fraction of the domain on a uniform grid)."""
    mask = np.asarray(mask, dtype=bool)
    return float(mask.mean()) if mask.size else float("nan")


def interior_distance(mask: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distance (grid units) from True nodes to the nearest False or off-grid node."""
    padded = np.pad(np.asarray(mask, dtype=bool), 1, constant_values=False)
    return distance_transform_edt(padded)[(slice(1, -1),) * padded.ndim]


def _closest_to_centroid(candidates: NDArray[np.bool_]) -> tuple[int, ...]:
    """Index of the candidate nearest to the candidates' centroid (first in C order on ties)."""
    idx = np.argwhere(candidates)
    d2 = np.sum((idx - idx.mean(axis=0)) ** 2, axis=1)
    return tuple(int(i) for i in idx[int(np.argmin(d2))])


def _ties(
    values: NDArray[np.float64], among: NDArray[np.bool_], best: Literal["max", "min"]
) -> NDArray[np.bool_]:
    """Nodes of `among` whose value equals the best one (to 1e-9 absolute)."""
    ref = values[among].max() if best == "max" else values[among].min()
    return among & np.isclose(values, ref, rtol=0.0, atol=1e-9)


RULE_INTERIOR = (
    "most interior point of the all-resolution feasible intersection (max Euclidean distance, "
    "grid units, to the nearest infeasible node or grid edge); ties -> lowest mean score "
    "(if given) -> nearest to the centroid of the tied nodes"
)
RULE_BEST_SCORE = (
    "lowest mean score over resolutions among the points feasible at every resolution "
    "(ties: most interior, then nearest the centroid)"
)
RULE_FALLBACK = (
    "intersection empty: point of highest min-over-resolutions P(feasible); "
    "ties -> nearest to the centroid of the tied nodes"
)


def choose_optimum(
    grid: Grid,
    p_by_resolution: Mapping[Hashable, ArrayLike] | Sequence[ArrayLike],
    mask_by_resolution: Mapping[Hashable, ArrayLike] | Sequence[ArrayLike],
    score: Mapping[Hashable, ArrayLike] | ArrayLike | None = None,
    rule: str = "interior",
    names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Pick the point among those feasible at every resolution, else the max min-P point.

    rule "interior": the most interior point (ties: lowest mean `score`); rule "best_score": the lowest mean
    `score` (ties: most interior), for when the thresholds leave most of the domain feasible. `score` (lower
    is better) is a grid array or per-resolution grids, averaged over resolutions. `names` name the grid's
    inputs (default: beta, gamma for a 2-input grid, else x0, x1, ...).
    Returns {<name>: value per input, feasible, p_feasible (min over resolutions), margin_grid, rule}.
    """
    if rule not in OPTIMUM_RULES:
        raise ValueError(f"rule = {rule!r}: allowed one of: {', '.join(OPTIMUM_RULES)}")
    if rule == "best_score" and score is None:
        raise ValueError("rule 'best_score' needs a score")
    arrays = [np.asarray(a, dtype=float) for a in grid]
    names = tuple(names) if names is not None else default_names(len(arrays))
    if len(names) != len(arrays):
        raise ValueError(f"{len(names)} names ({', '.join(names)}) for a grid of {len(arrays)} inputs")
    shape = arrays[0].shape
    p_min = _stack(p_by_resolution, "p_feasible").astype(float).min(axis=0)
    inter = intersect(mask_by_resolution)
    if p_min.shape != shape or inter.shape != shape:
        raise ValueError(
            f"grid shape {shape} does not match P {p_min.shape} / masks {inter.shape}"
        )
    if inter.any():
        dist = interior_distance(inter)
        mean_score = _mean_score(score, shape)
        if rule == "best_score" and np.isfinite(mean_score[inter]).any():
            tied = _ties(mean_score, inter & np.isfinite(mean_score), "min")
            tied = _ties(dist, tied, "max")
            idx, rule_text = _closest_to_centroid(tied), RULE_BEST_SCORE
        else:
            tied = _ties(dist, inter, "max")
            if mean_score is not None and np.isfinite(mean_score[tied]).any():
                tied = _ties(mean_score, tied & np.isfinite(mean_score), "min")
            idx, rule_text = _closest_to_centroid(tied), RULE_INTERIOR
        rule, margin = rule_text, float(dist[idx])
    else:
        finite = np.isfinite(p_min)
        if not finite.any():
            raise ValueError("P(feasible) is NaN everywhere")
        idx, rule, margin = _closest_to_centroid(_ties(p_min, finite, "max")), RULE_FALLBACK, 0.0
    return {
        **{name: float(a[idx]) for name, a in zip(names, arrays)},
        "feasible": bool(inter[idx]),
        "p_feasible": float(p_min[idx]),
        "margin_grid": margin,
        "rule": rule,
    }


def _mean_score(
    score: Mapping[Hashable, ArrayLike] | ArrayLike | None, shape: tuple[int, ...]
) -> NDArray[np.float64] | None:
    """Average a grid score (or per-resolution grids) to one grid array."""
    if score is None:
        return None
    arr = _stack(score, "score") if isinstance(score, Mapping) else np.asarray(score, dtype=float)
    if arr.shape == shape:
        return arr.astype(float)
    if arr.shape[1:] == shape:
        return np.nanmean(arr.astype(float), axis=0)
    raise ValueError(f"score shape {arr.shape} does not match grid {shape}")


def pareto_front(df: pd.DataFrame, objectives: Mapping[str, str]) -> pd.Series:
    """Boolean Series: rows not dominated by any other 'ok' row (non-ok or NaN rows are False)."""
    signs = {}
    for name, sense in objectives.items():
        if sense not in ("min", "max"):
            raise ValueError(f"objective {name!r}: sense must be 'min' or 'max', got {sense!r}")
        if name not in df.columns:
            raise ValueError(f"objective {name!r} is not a column of the table")
        signs[name] = 1.0 if sense == "min" else -1.0
    values = df[list(signs)].to_numpy(dtype=float) * np.array(list(signs.values()))
    ok = np.all(np.isfinite(values), axis=1)
    if "status" in df.columns:
        ok &= (df["status"] == "ok").to_numpy()
    front = np.zeros(len(df), dtype=bool)
    front[np.flatnonzero(ok)] = _non_dominated(values[ok])
    return pd.Series(front, index=df.index, name="pareto")


def _non_dominated(v: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Rows of v (all minimised) that no other row weakly beats everywhere and strictly once."""
    if v.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    le = np.all(v[:, None, :] <= v[None, :, :], axis=2)
    lt = np.any(v[:, None, :] < v[None, :, :], axis=2)
    dominated = np.any(le & lt, axis=0)
    return ~dominated
