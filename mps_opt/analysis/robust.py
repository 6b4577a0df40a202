"""Robust calibration over scenes: combine member studies' surfaces into one feasible region and optimum.

Each member (a scene, with its own resolutions, objectives and thresholds) gives its feasible mask on a common
evaluation grid over the shared inputs: the AND over its resolutions of the surface means meeting its thresholds
(select.feasible_mask, with P(stable) >= 0.5 under the mask policy), as its own analysis does. The robust region is
the AND over members; in it the robust optimum is the lowest mean over resolutions of one member's score surface
(select.choose_optimum, rule best_score; ties: most interior), or, if no point is feasible for all, the point of
highest min P(feasible). Pure functions over fitted surfaces (no simulation, no files).

What the report reads off (docs/robust.md):
* which member binds: dropping a member's constraints moves the optimum by more than one grid step (it binds at
  the optimum); a member whose removal enlarges the region but leaves the optimum cuts the region only;
* how far the robust optimum is from each member's own (its study's optimum under its own rule, or the
  best-score point of its region alone), in the unit square of the ranges, and what the score member's score
  costs at the robust point against its own optimum.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mps_opt.analysis.select import (
    SurfaceLike,
    StabilityLike,
    area_fraction,
    choose_optimum,
    feasible_mask,
    grid_points,
    intersect,
    p_feasible,
)

__all__ = ["MemberSurfaces", "RobustResult", "combine", "range_unit"]


@dataclass(frozen=True)
class MemberSurfaces:
    """One member's fitted surfaces (primary policy) per resolution label, its thresholds and score."""

    label: str
    surfaces: Mapping[str, Mapping[str, SurfaceLike]]
    stability: Mapping[str, StabilityLike | None]
    thresholds: Mapping[str, str]
    score: str | None = None
    own_optimum: Mapping[str, Any] | None = None
    """The member study's own optimum (its summary's), if known; else its region's best-score point."""


@dataclass(frozen=True)
class RobustResult:
    masks: dict[str, np.ndarray]
    """Member label -> feasible mask (AND over its resolutions)."""
    p: dict[str, np.ndarray]
    """Member label -> min over its resolutions of P(feasible)."""
    region: np.ndarray
    areas: dict[str, float]
    optimum: dict[str, Any]
    members: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per member: area, own optimum, distance to the robust optimum, P at it, binds, optimum without it."""


def range_unit(axes: Sequence[Any], X: np.ndarray) -> np.ndarray:
    """Input values (n, d) to the unit cube of the axes' ranges (log10 on log axes)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    out = np.empty_like(X)
    for j, a in enumerate(axes):
        lo, hi, x = a.lo, a.hi, X[:, j]
        if a.log:
            lo, hi, x = np.log10(lo), np.log10(hi), np.log10(x)
        out[:, j] = (x - lo) / (hi - lo)
    return out


def _member_masks(m: MemberSurfaces, grid) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per resolution: the feasible mask and P(feasible) of one member (infeasible where a surface is missing)."""
    pts = grid_points(grid)
    shape = np.shape(grid[0])
    masks, probs = {}, {}
    for res, by_obj in m.surfaces.items():
        if any(o not in by_obj for o in m.thresholds):
            masks[res], probs[res] = np.zeros(shape, bool), np.zeros(shape)
            continue
        clf = m.stability.get(res)
        mask = feasible_mask(by_obj, m.thresholds, grid)
        if clf is not None:
            mask &= np.asarray(clf.predict_proba_stable(pts)).reshape(shape) >= 0.5
        masks[res] = mask
        probs[res] = p_feasible(by_obj, m.thresholds, grid, p_stable=clf)
    return masks, probs


def _score_grids(m: MemberSurfaces, grid) -> dict[str, np.ndarray]:
    pts = grid_points(grid)
    shape = np.shape(grid[0])
    return {r: np.asarray(by[m.score].predict(pts)[0]).reshape(shape)
            for r, by in m.surfaces.items() if m.score and m.score in by}


def _optimum(grid, probs: dict, masks: dict, scores: dict, names) -> dict[str, Any]:
    return choose_optimum(grid, probs, masks, score=scores or None, rule="best_score" if scores else "interior",
                          names=names)


def combine(members: Sequence[MemberSurfaces], grid, score_member: str, names: Sequence[str],
            axes: Sequence[Any]) -> RobustResult:
    """The robust region and optimum of `members` on `grid` (module docstring); `axes` (with lo, hi, log) give
    the unit square the distances are measured in."""
    if len(members) < 2:
        raise ValueError("combine: a robust calibration needs at least 2 members")
    by_label = {m.label: m for m in members}
    if score_member not in by_label:
        raise ValueError(f"score member {score_member!r} not among {', '.join(by_label)}")
    per_res: dict[str, tuple[dict, dict]] = {m.label: _member_masks(m, grid) for m in members}
    masks = {k: intersect(v[0]) for k, v in per_res.items()}
    p = {k: np.min(np.stack(list(v[1].values())), axis=0) for k, v in per_res.items()}
    scores = _score_grids(by_label[score_member], grid)

    def flat(labels):
        fm = {f"{k}:{r}": a for k in labels for r, a in per_res[k][0].items()}
        fp = {f"{k}:{r}": a for k in labels for r, a in per_res[k][1].items()}
        return fm, fp

    labels = list(by_label)
    fm, fp = flat(labels)
    optimum = _optimum(grid, fp, fm, scores, names)
    region = intersect(list(masks.values()))
    areas = {**{k: area_fraction(v) for k, v in masks.items()}, "robust": area_fraction(region)}
    step = 1.0 / (np.shape(grid[0])[0] - 1)
    x_opt = np.array([[optimum[n] for n in names]])
    u_opt = range_unit(axes, x_opt)[0]
    idx = _index_of(grid, x_opt[0], axes)
    out: dict[str, dict[str, Any]] = {}
    for k in labels:
        m = by_label[k]
        own = dict(m.own_optimum) if m.own_optimum else _optimum(grid, per_res[k][1], per_res[k][0],
                                                                _score_grids(m, grid), names)
        u_own = range_unit(axes, np.array([[own[n] for n in names]]))[0]
        others = [x for x in labels if x != k]
        if len(others) >= 2 or score_member in others:
            ofm, ofp = flat(others)
            without = _optimum(grid, ofp, ofm, scores if score_member in others else {}, names)
        else:  # only the other member is left and it is not the score member: its own best
            om = by_label[others[0]]
            without = _optimum(grid, per_res[others[0]][1], per_res[others[0]][0], _score_grids(om, grid), names)
        u_wo = range_unit(axes, np.array([[without[n] for n in names]]))[0]
        region_wo = intersect([masks[x] for x in others])
        moves = float(np.linalg.norm(u_wo - u_opt))
        out[k] = {"area": areas[k], "own_optimum": own, "distance_to_own": float(np.linalg.norm(u_opt - u_own)),
                  "p_at_robust": float(p[k][idx]), "feasible_at_robust": bool(masks[k][idx]),
                  "optimum_without": without, "optimum_moves_without": moves,
                  "area_without": area_fraction(region_wo),
                  "binds": bool(moves > step * (1 + 1e-9)),
                  "cuts_region": bool(area_fraction(region_wo) > areas["robust"] + 1e-12)}
    if scores:
        mean = np.nanmean(np.stack(list(scores.values())), axis=0)
        own = out[score_member]["own_optimum"]
        optimum = {**optimum, "score": float(mean[idx]),
                   "score_at_own_optimum": float(mean[_index_of(grid, [own[n] for n in names], axes)])}
    return RobustResult(masks=masks, p=p, region=region, areas=areas, optimum=optimum, members=out)


def _index_of(grid, x, axes) -> tuple[int, ...]:
    """The grid node nearest to point x (values in input order), in the unit square of the ranges."""
    d = np.sum((range_unit(axes, grid_points(grid)) - range_unit(axes, np.array([x], dtype=float))) ** 2, axis=1)
    return np.unravel_index(int(np.argmin(d)), np.shape(grid[0]))
