"""Response-surface analysis of a finished study: Kriging surfaces per resolution and objective under
both diverged-run policies, LOO diagnostics, the threshold filter on a grid over the study's 1-4 inputs,
P(feasible), the optimum, the standard point's records and the Pareto runs.

Surfaces take inputs in their own units (columns named like the study's axes) and map them to the unit
cube themselves (``Study.space``); the evaluation grid spans each axis' range (log-spaced on a log axis).

Policies (how runs that diverged or failed enter the surfaces):

* ``clip``: such a run takes the objective's ``diverged_value`` (default its ``clip``), every value is
  capped at ``clip``, and the surfaces alone decide feasibility;
* ``mask``: such runs are left out of the surfaces, and a GP classifier of P(stable) multiplies
  P(feasible) (the feasible mask also needs P(stable) >= 0.5).

The study's ``surrogate.diverged_policy`` is the primary one (summary, optimum); the other is computed
beside it so the report can show the difference.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mps_opt.analysis.select import (
    Grid, StabilityLike, SurfaceLike, area_fraction, choose_optimum, feasible_mask, grid_points, intersect,
    p_feasible, parse_thresholds,
)
from mps_opt.space import default_names
from mps_opt.analysis.surrogate import Surface, SurfaceSpec, divergence_classifier, fit_surface
from mps_opt.analysis.binding import filter_binding
from mps_opt.analysis.optimum_region import optimum_region
from mps_opt.analysis.tables import diagnostics, pareto_runs, standard_records
from mps_opt.study.axes import DOMAIN_WARN_FRACTION
from mps_opt.analysis.rows import METRICS, USABLE, Resolution, passes_filter, resolutions, rows_of
from mps_opt.study.definition import POLICIES, ObjectiveSettings, Study
from mps_opt.analysis.surrogates_file import SURROGATES_NAME, load_surrogates, save_surrogates

__all__ = [  # METRICS ... passes_filter, SURROGATES_NAME ... load_surrogates: re-exported (their modules below)
    "METRICS", "USABLE", "Resolution", "PolicyResult", "Analysis", "resolutions", "rows_of", "make_grid",
    "fit_policy", "filter_surfaces", "analyse", "SURROGATES_NAME", "save_surrogates", "load_surrogates",
    "passes_filter", "point_grid", "p_at_point",
]

LOG_FLOOR = 1e-9
"""Smallest value a log surface is fitted to (objective units): an exact 0 would be log(0)."""


@dataclass(frozen=True, eq=False)
class PolicyResult:
    """Surfaces, filter and optimum under one diverged-run policy; dicts are keyed by resolution label."""

    policy: str
    surfaces: Mapping[str, Mapping[str, Surface]]
    stability: Mapping[str, StabilityLike | None]
    means: Mapping[str, Mapping[str, NDArray[np.float64]]]
    masks: Mapping[str, NDArray[np.bool_]]
    p: Mapping[str, NDArray[np.float64]]
    intersection: NDArray[np.bool_]
    areas: Mapping[str, float]
    optimum: Mapping[str, Any]
    optimum_metrics: Mapping[str, Mapping[str, Mapping[str, float]]]
    optimum_p: Mapping[str, float]


@dataclass(frozen=True, eq=False)
class Analysis:
    """Everything the report and summary need, computed from the results table only."""

    study: Study
    results: pd.DataFrame
    resolutions: tuple[Resolution, ...]
    grid: Grid | None
    thresholds: Mapping[str, str]
    policies: Mapping[str, PolicyResult]
    primary: str
    standard: Mapping[str, Mapping[str, Any]]
    pareto: pd.DataFrame
    diagnostics: pd.DataFrame
    warnings: tuple[str, ...]
    binding: Mapping[str, Any] | None = None
    """Does the filter bind (mps_opt.analysis.binding.filter_binding), for the primary policy."""
    region: Mapping[str, Any] | None = None
    """The optimum as a region: P(best) and the 95 % credible set (mps_opt.analysis.optimum_region)."""
    holdout: Mapping[str, Any] | None = None
    """Held-out validation of the primary surfaces (mps_opt.analysis.holdout.holdout_check)."""

    @property
    def inputs(self) -> tuple[str, ...]:
        """The study's input (axis) names, in column order of the grid and the surfaces."""
        return self.study.inputs

    @property
    def main(self) -> PolicyResult | None:
        """The primary policy's result (None when the study fits no surfaces)."""
        return self.policies.get(self.primary)

    @property
    def finest(self) -> Resolution:
        """The resolution with the smallest d/h (of the highest dimension on ties)."""
        return min(self.resolutions, key=lambda r: (r.dh, -r.dim))


# --------------------------------------------------------------------------- basics


def make_grid(study: Study, n: int | None = None) -> Grid:
    """Grid of n points per axis over the study's ranges (log-spaced on log axes): one array per axis, of
    shape (n,) * d with the *last* axis varying slowest (for (beta, gamma) the arrays of
    np.meshgrid(betas, gammas), indexing 'xy', as before)."""
    n = n or study.select.grid
    values = [a.range_values(n) for a in study.axes]
    return tuple(reversed(np.meshgrid(*reversed(values), indexing="ij")))  # type: ignore[return-value]


def point_grid(values: Sequence[float]) -> Grid:
    """A one-node grid at one point (values in axis order)."""
    return tuple(np.array([float(v)]) for v in values)


# --------------------------------------------------------------------------- surfaces


def _targets(y: NDArray[np.float64], bad: NDArray[np.bool_], obj: ObjectiveSettings,
             policy: str) -> tuple[NDArray[np.float64], NDArray[np.bool_] | None]:
    """Objective values and diverged flags as passed to fit_surface under ``policy``."""
    bad = bad | ~np.isfinite(y)
    if policy == "clip":
        fill = obj.diverged_fill
        if bad.any() and fill is None:
            raise ValueError("diverged runs present but the objective has no clip / diverged_value")
        y = np.where(bad, fill if fill is not None else np.nan, y)
        flags = None
    else:
        flags = bad
    if obj.log:
        y = np.where(np.isfinite(y), np.maximum(y, LOG_FLOOR), y)
    return y, flags


def fit_policy(rows: pd.DataFrame, study: Study, policy: str,
               ) -> tuple[dict[str, Surface], StabilityLike | None, list[str]]:
    """Fit every objective's surface of one resolution under ``policy``; returns warnings too."""
    X = rows[list(study.inputs)].to_numpy(float)
    space = study.space
    bad = (rows["status"] != "ok").to_numpy()
    surfaces: dict[str, Surface] = {}
    notes: list[str] = []
    for name, obj in study.surrogate.objectives.items():
        if name not in rows.columns:
            notes.append(f"{policy}: objective {name!r} is not a column of the results; not fitted")
            continue
        y, flags = _targets(rows[name].to_numpy(float), bad, obj, policy)
        spec = SurfaceSpec(name, log=obj.log, clip=obj.clip, diverged_policy=policy)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # bound hits are reported from Surface.bounds_hit
                surfaces[name] = fit_surface(X, y, spec, diverged=flags,
                                             n_restarts=study.surrogate.restarts, space=space)
        except ValueError as exc:
            notes.append(f"{policy}: {name} not fitted: {exc}")
    stability = None
    if policy == "mask":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            stability = divergence_classifier(X, bad, space=space)
    return surfaces, stability, notes


def filter_surfaces(
    surfaces: Mapping[str, Mapping[str, SurfaceLike]],
    stability: Mapping[str, StabilityLike | None],
    thresholds: Mapping[str, str],
    grid: Grid,
    score: str | None = None,
    rule: str = "interior",
    names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Masks, P(feasible), intersection, areas and optimum (select.choose_optimum `rule`) per resolution label.

    A resolution lacking a thresholded surface is infeasible everywhere (mask False, P = 0). With a
    stability classifier the mask also needs P(stable) >= 0.5 and P is multiplied by P(stable).
    `names` name the grid's inputs in the optimum (default: the surfaces' input names).
    Works on surfaces loaded from ``surrogates.pkl``: re-filtering needs no simulation.
    """
    parsed = parse_thresholds(thresholds)
    shape = np.shape(grid[0])
    if names is None:
        names = next((s.space.names for by in surfaces.values() for s in by.values() if hasattr(s, "space")),
                     default_names(len(grid)))
    pts = grid_points(grid)
    masks, probs, scores = {}, {}, {}
    for res, by_obj in surfaces.items():
        if any(t.objective not in by_obj for t in parsed):
            masks[res], probs[res] = np.zeros(shape, bool), np.zeros(shape)
            continue
        clf = stability.get(res)
        mask = feasible_mask(by_obj, parsed, grid)
        if clf is not None:
            mask &= clf.predict_proba_stable(pts).reshape(shape) >= 0.5
        masks[res] = mask
        probs[res] = p_feasible(by_obj, parsed, grid, p_stable=clf)
        if score is not None and score in by_obj:
            scores[res] = by_obj[score].predict(pts)[0].reshape(shape)
    inter = intersect(masks)
    optimum = choose_optimum(grid, probs, masks, score=scores or None,
                             rule=rule if scores else "interior", names=names)
    areas = {**{r: area_fraction(m) for r, m in masks.items()}, "intersection": area_fraction(inter)}
    return {"masks": masks, "p": probs, "intersection": inter, "areas": areas, "optimum": optimum}


def _at_point(surfaces: Mapping[str, SurfaceLike], values: Sequence[float]) -> dict[str, dict]:
    """Surface mean and std of every objective at one point (values in axis order), objective units."""
    out = {}
    for name, s in surfaces.items():
        mean, std = s.predict(np.array([list(values)], dtype=float))
        out[name] = {"mean": float(mean[0]), "std": float(std[0])}
    return out


def p_at_point(surfaces: Mapping[str, SurfaceLike], stability: StabilityLike | None,
               thresholds: Mapping[str, str], values: Sequence[float]) -> float:
    """P(feasible) of one resolution at one point (0 if a thresholded objective has no surface)."""
    if not all(t.objective in surfaces for t in parse_thresholds(thresholds)):
        return 0.0
    return float(np.ravel(p_feasible(surfaces, thresholds, point_grid(values), p_stable=stability))[0])


def _policy(df: pd.DataFrame, study: Study, res_list: Sequence[Resolution], grid: Grid,
            thresholds: Mapping[str, str], policy: str) -> tuple[PolicyResult, list[str]]:
    """Fit, filter and choose under one policy."""
    surfaces, stability, notes = {}, {}, []
    for res in res_list:
        s, clf, n = fit_policy(rows_of(df, res), study, policy)
        surfaces[res.label], stability[res.label] = s, clf
        notes += [f"{res.label} {x}" for x in n]
    f = filter_surfaces(surfaces, stability, thresholds, grid, score=study.select.score, rule=study.select.rule,
                        names=study.inputs)
    pts = grid_points(grid)
    means = {r: {o: s.predict(pts)[0].reshape(np.shape(grid[0])) for o, s in by.items()}
             for r, by in surfaces.items()}
    values = [f["optimum"][n] for n in study.inputs]
    opt_p = {r: p_at_point(by, stability[r], thresholds, values) for r, by in surfaces.items()}
    result = PolicyResult(
        policy=policy, surfaces=surfaces, stability=stability, means=means, masks=f["masks"],
        p=f["p"], intersection=f["intersection"], areas=f["areas"], optimum=f["optimum"],
        optimum_metrics={r: _at_point(by, values) for r, by in surfaces.items()}, optimum_p=opt_p)
    return result, notes


def analyse(df: pd.DataFrame, study: Study, thresholds: Mapping[str, str] | None = None) -> Analysis:
    """Full analysis of a results table; ``thresholds`` replaces the study's [filter] if given."""
    thresholds = dict(thresholds if thresholds is not None else study.filter)
    res_list = resolutions(df[df["status"].isin(USABLE)]) if len(df) else ()
    notes: list[str] = []
    policies: dict[str, PolicyResult] = {}
    grid = None
    if study.fits_surfaces and res_list:
        grid = make_grid(study)
        primary = study.surrogate.diverged_policy
        for policy in (primary, *[p for p in POLICIES if p != primary]):
            policies[policy], n = _policy(df, study, res_list, grid, thresholds, policy)
            notes += n
        notes += _domain_notes(study)
    elif study.surrogate.fit:
        notes.append(f"surfaces not fitted: the study's design is {study.design!r} (a list of points)")
    diag, n = diagnostics(policies)
    binding = None
    main = policies.get(study.surrogate.diverged_policy)
    if main is not None and thresholds:
        def refilter(th):
            return filter_surfaces(main.surfaces, main.stability, th, grid, score=study.select.score,
                                   rule=study.select.rule, names=study.inputs)
        binding = filter_binding(df, res_list, main, thresholds, grid, study.inputs, refilter)
    region = None
    if main is not None and study.select.score:
        region = optimum_region(study, main.surfaces, thresholds, study.select.score, main.optimum)
    return Analysis(
        study=study, results=df, resolutions=tuple(res_list), grid=grid, thresholds=thresholds,
        policies=policies, primary=study.surrogate.diverged_policy,
        standard=standard_records(df, study, res_list), pareto=pareto_runs(df, study, res_list), diagnostics=diag,
        warnings=tuple(notes + n), binding=binding, region=region)


def _domain_notes(study: Study) -> list[str]:
    """Axes whose range is a small part of the domain the surrogates map to [0, 1]."""
    return [f"input {a.name}: its range [{a.lo:g}, {a.hi:g}] is {a.span_fraction:.0%} of the domain "
            f"[{a.domain[0]:g}, {a.domain[1]:g}] the surfaces map to [0, 1] (the field's bounds); if its "
            f"length-scales sit on a bound, set [study.domain] {a.key} = [{a.lo:g}, {a.hi:g}]"
            for a in study.axes if not a.domain_given and a.span_fraction < DOMAIN_WARN_FRACTION]


