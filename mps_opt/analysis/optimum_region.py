"""The optimum as a region: how likely each point is to be the best, from joint posterior draws of the score
surfaces, and the set of points that cannot be told apart from the best.

Draws are of the latent function without the white-noise term (a run's noise is not a property of the
point), jointly over a coarse grid, per resolution; a draw's score is the mean over resolutions in objective
units (log surfaces exponentiated), restricted to the points every resolution's mean surfaces call feasible
(the same mask the point optimum uses). P(best) of a node is the share of draws in which it has the lowest
score; the credible set is the smallest set of nodes holding 95 % of that probability. A small set around
the point optimum means the data pin it down; a set spread over the domain means the surface is flat within
its noise and the point optimum is one of many equivalent choices (Rasmussen & Williams 2006, sec. 2.2).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve

__all__ = ["latent_draws", "optimum_region", "region_summary", "REGION_NODES", "DRAWS", "CREDIBLE"]

REGION_NODES = 1600
"""At most this many grid nodes in the joint draw (a dense covariance: 1600^2 doubles = 20 MB)."""
DRAWS = 1000
CREDIBLE = 0.95


def latent_draws(surface: Any, Xq: NDArray[np.float64], draws: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """(draws, nodes) joint samples of the noise-free latent GP of ``surface`` at Xq (input units), in the
    fitted space (log space for log surfaces)."""
    gp = surface.gp
    U = surface.space.to_unit(Xq)
    signal = gp.kernel_.k1  # ConstantKernel * Matern; k2 is the white noise
    Ks = signal(U, gp.X_train_)
    mean = Ks @ gp.alpha_
    v = cho_solve((gp.L_, True), Ks.T)
    cov = signal(U) - Ks @ v
    offset, scale = surface.y_mean, surface.y_scale  # the fit's normalize_y constants (Surface keeps them)
    cov = 0.5 * (cov + cov.T)
    w, V = np.linalg.eigh(cov)
    root = V * np.sqrt(np.clip(w, 0.0, None))
    z = rng.standard_normal((draws, root.shape[1]))
    return offset + scale * (mean[None, :] + z @ root.T)


def _coarse_axes(study: Any, nodes: int) -> list[NDArray[np.float64]]:
    """Per input, evenly spaced values over its range (log-spaced on log axes), nodes**(1/d) of them."""
    per = max(3, int(np.floor(nodes ** (1.0 / len(study.axes)))))
    out = []
    for a in study.axes:
        out.append(np.geomspace(a.lo, a.hi, per) if a.log else np.linspace(a.lo, a.hi, per))
    return out


def optimum_region(study: Any, surfaces: Mapping[str, Mapping[str, Any]], thresholds: Mapping[str, str],
                   score: str, point: Mapping[str, float], seed: int = 0, draws: int = DRAWS,
                   nodes: int = REGION_NODES) -> dict[str, Any] | None:
    """P(best) on a coarse grid and the 95 % credible set; None without a score surface at every resolution.

    Returns {"axes": {name: values}, "p_best": array (grid shape), "credible": bool array, "set_size",
    "set_fraction" (of the feasible nodes), "p_best_max", "p_point" (P(best) of the node nearest ``point``),
    "bounds": {name: [lo, hi] of the credible set}, "feasible_nodes", "draws"}."""
    from mps_opt.analysis.select import feasible_mask, grid_points, intersect

    if not surfaces or any(score not in by for by in surfaces.values()):
        return None
    axes = _coarse_axes(study, nodes)
    grid = tuple(np.meshgrid(*axes, indexing="ij"))
    pts = grid_points(grid)
    masks = {r: feasible_mask(by, thresholds, grid) for r, by in surfaces.items()} if thresholds else {}
    feasible = intersect(masks).ravel() if masks else np.ones(pts.shape[0], bool)
    if not feasible.any():
        return None
    rng = np.random.default_rng(seed)
    total = np.zeros((draws, int(feasible.sum())))
    for by in surfaces.values():
        s = by[score]
        latent = latent_draws(s, pts[feasible], draws, rng)
        total += s.spec.from_latent(latent)
    total /= len(surfaces)
    best = np.argmin(total, axis=1)
    p = np.bincount(best, minlength=total.shape[1]) / draws
    order = np.argsort(p)[::-1]
    keep = order[: int(np.searchsorted(np.cumsum(p[order]), CREDIBLE) + 1)]
    p_full = np.zeros(pts.shape[0])
    p_full[feasible] = p
    cred = np.zeros(pts.shape[0], bool)
    cred[np.flatnonzero(feasible)[keep]] = True
    shape = np.shape(grid[0])
    names = study.inputs
    q = np.array([[float(point[n]) for n in names]])
    unit = study.space.to_unit
    nearest = int(np.argmin(((unit(pts) - unit(q)) ** 2).sum(axis=1)))
    bounds = {n: [float(pts[cred, k].min()), float(pts[cred, k].max())] for k, n in enumerate(names)}
    return {"axes": {n: a for n, a in zip(names, axes)}, "p_best": p_full.reshape(shape),
            "credible": cred.reshape(shape), "set_size": int(cred.sum()),
            "set_fraction": float(cred.sum() / feasible.sum()), "p_best_max": float(p.max()),
            "p_point": float(p_full[nearest]), "bounds": bounds, "feasible_nodes": int(feasible.sum()),
            "draws": draws}


def region_summary(region: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The JSON-able part of ``optimum_region``'s answer (no arrays)."""
    if region is None:
        return None
    return {k: region[k] for k in ("set_size", "set_fraction", "p_best_max", "p_point", "bounds",
                                   "feasible_nodes", "draws")}

