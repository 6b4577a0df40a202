"""Adaptive (sequential) design of a study: where to run next, from the runs so far.

Pure and deterministic: ``next_points(axes, settings, criteria, observed)`` fits the study's response
surfaces on the observations, and returns the next batch of points, or none with the reason the design stopped.
The same observations give the same batch, so a killed study replays on restart: initial design -> its records
exist -> fit -> the same next batch -> ... until a batch has no records yet.

* Initial design: the ranges' ``initial_boundary`` points (corners, and edge midpoints; by default both for
  d <= 2, corners for d = 3: the optimum and feasibility boundaries of stabilisation-parameter studies sit on
  the range's edges, where no space-filling point falls), then ``initial_size`` scrambled Sobol' points seeded
  by the study's ``seed`` (the ``sobol`` design's points; default 4 d + 2): ``initial_count`` points in all.
* Surfaces: the analysis' Kriging fits (mps_opt.analysis.surrogate.fit_surface: Matern-5/2 + white noise, the
  study's restarts and diverged-run policy) of each thresholded objective and of the score, per resolution.
  Diverged and failed runs enter as in the analysis: under ``clip`` they take the objective's
  ``diverged_value`` (else its ``clip``) and every value is capped at ``clip``; under ``mask`` they are left out
  and a GP classifier's P(stable) multiplies P(feasible).
* P(feasible)(x) = prod over resolutions r and thresholds j of Phi(s_j (t_j - mu_rj(x)) / sigma_rj(x))
  [x P_r(stable)], in the surfaces' latent (log) space, s_j = +1 for '<' and -1 for '>'
  (mps_opt.analysis.select.p_feasible): the study needs feasibility at every resolution.
* Boundary term: max over (r, j) of EFF_rj(x) / s_rj x prod of the other factors of P(feasible), with EFF the
  expected feasibility function of Bichon et al. (2008) at epsilon = 2 sigma and s_rj the surface's latent data
  std (so the constraints compare in their own units); the other factors keep a constraint's boundary that
  another constraint or resolution already excludes from attracting points.
* Optimum term (rule ``best_score``): EI(x) x P(feasible)(x), the expected improvement (Jones, Schonlau & Welch
  1998) of the score's latent mean over resolutions below the best observed point that met every threshold at
  every resolution, weighted by P(feasible) (Schonlau et al. 1998; Gardner et al. 2014); while no observed point
  is feasible, P(feasible) alone.
* Rule: the design's m-th added point (counted over all batches) uses the boundary term for even m and the
  optimum term for odd m; with rule ``interior`` (the optimum is the feasible region's most interior point) or
  without a score every point uses the boundary term, without thresholds the optimum term.
* Batch: each term is maximised over ``CANDIDATES`` seeded Sobol' points (rounded like the designs, the observed
  ones left out); after each pick every surface is conditioned on a "kriging believer" value at it, the posterior
  mean there: the means stay, the variances shrink near the pick (hyperparameters fixed), so the batch's
  points differ. A term that is zero everywhere, or surfaces that cannot be fitted, give the candidate farthest
  from every run (maximin).
* Stop: ``max_runs`` points observed; or the uncertain share of the domain (nodes of the select grid, 101 x 101
  for two inputs, with 0.05 < P(feasible) < 0.95, P of the mean surfaces: the fitted white noise left out of
  sigma, Surface.predict_latent(noise=False), since a run's own scatter is not something more runs remove and
  with it the share of a noisy objective never falls below the band its noise spans) below
  ``uncertain_tolerance`` and the predicted optimum
  (select.choose_optimum with the study's rule, on that grid) moved less than ``optimum_tolerance`` (unit cube of
  the ranges) over each of the last two batches.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.stats import norm
from threadpoolctl import threadpool_limits

from mps_opt.analysis.study_analysis import LOG_FLOOR
from mps_opt.analysis.study_analysis import _targets as analysis_targets
from mps_opt.analysis.select import choose_optimum, feasible_mask, grid_points, p_feasible
from mps_opt.analysis.surrogate import Surface, SurfaceSpec, divergence_classifier, fit_surface
from mps_opt.study.adaptive_settings import AdaptiveSettings, initial_count
from mps_opt.study.axes import Axis, input_space
from mps_opt.study.criteria import OPTIMUM_RULES, Threshold
from mps_opt.study.designs import adaptive_initial, draw_unit, sample_points
from mps_opt.study.settings import POLICIES, ObjectiveSettings

__all__ = ["Criteria", "Observation", "Step", "CANDIDATES", "UNCERTAIN_BAND", "initial_design", "candidate_points",
           "next_points", "expected_feasibility", "expected_improvement", "range_unit"]

Point = tuple[float, ...]
CANDIDATES = 2048
"""Sobol' candidate points each term is maximised over."""
CANDIDATE_SEED_OFFSET = 104729
"""Added to the study seed for the candidates, so they are not the initial design's own Sobol' points."""
UNCERTAIN_BAND = (0.05, 0.95)
"""P(feasible) strictly inside this band counts a grid node as uncertain."""
EFF_EPSILON = 2.0
"""Half-width of Bichon's feasibility band in posterior standard deviations."""
BOUNDARY, OPTIMUM, SPACE_FILLING = "boundary", "optimum", "space-filling"


@dataclass(frozen=True)
class Criteria:
    """What the design learns, from the study's own settings: the [filter] thresholds (met at every resolution),
    the [select] score and rule, the objectives' log / clip / diverged values, the diverged-run policy, the
    surfaces' optimizer restarts, the select grid (points per input) and the seed of the candidates."""

    thresholds: tuple[Threshold, ...]
    score: str | None
    objectives: Mapping[str, ObjectiveSettings]
    resolutions: tuple[str, ...]
    policy: str = "clip"
    rule: str = "best_score"
    restarts: int = 5
    grid: int = 101
    seed: int = 0

    def __post_init__(self) -> None:
        for t in self.thresholds:
            if t.objective not in self.objectives:
                raise ValueError(f"criteria: thresholded objective {t.objective!r} has no surrogate settings")
        if self.score is not None and self.score not in self.objectives:
            raise ValueError(f"criteria: score {self.score!r} has no surrogate settings")
        if self.policy not in POLICIES:
            raise ValueError(f"criteria: policy = {self.policy!r}: allowed one of {', '.join(POLICIES)}")
        if self.rule not in OPTIMUM_RULES:
            raise ValueError(f"criteria: rule = {self.rule!r}: allowed one of {', '.join(OPTIMUM_RULES)}")
        if not self.resolutions or len(set(self.resolutions)) != len(self.resolutions):
            raise ValueError(f"criteria: resolutions = {self.resolutions!r}: expected distinct labels")
        if self.grid < 3:
            raise ValueError(f"criteria: grid = {self.grid}: expected >= 3 points per input")

    @property
    def fitted(self) -> tuple[str, ...]:
        """Objectives the design fits: the thresholded ones, then the score."""
        names = [t.objective for t in self.thresholds]
        if self.score is not None:
            names.append(self.score)
        return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class Observation:
    """One run: its design point (axis order), resolution label, status and metrics (objective units)."""

    point: Point
    resolution: str
    status: str
    metrics: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Step:
    """One decision of the design, made on ``observed`` design points: the next batch (empty when stopped) with
    each point's term and acquisition value, the stop reason, and the state the stop rule read."""

    observed: int
    points: tuple[Point, ...]
    terms: tuple[str, ...]
    acquisition: tuple[float, ...]
    stop: str | None
    uncertain_share: float | None
    optimum: Point | None
    optimum_moves: tuple[float, ...] = ()
    note: str | None = None

    def to_dict(self, names: Sequence[str]) -> dict[str, Any]:
        """JSON-ready (no NaN): points and the optimum by input name."""
        def named(p: Point) -> dict[str, float]:
            return dict(zip(names, p))
        return {"observed": self.observed, "points": [named(p) for p in self.points], "terms": list(self.terms),
                "acquisition": [_finite(v) for v in self.acquisition], "stop": self.stop,
                "uncertain_share": _finite(self.uncertain_share),
                "optimum": None if self.optimum is None else named(self.optimum),
                "optimum_moves": [_finite(v) for v in self.optimum_moves], "note": self.note}


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


# --------------------------------------------------------------------------- points


def initial_design(axes: Sequence[Axis], settings: AdaptiveSettings, seed: int) -> tuple[Point, ...]:
    """The design's ``initial_count`` first points: the ranges' boundary points, then the Sobol' ones
    (mps_opt.study.designs.adaptive_initial, as the study's ``points``)."""
    return adaptive_initial(axes, settings.initial_size, seed, settings.initial_boundary)


def candidate_points(axes: Sequence[Axis], seed: int) -> tuple[Point, ...]:
    """The CANDIDATES seeded Sobol' points the terms are maximised over, rounded like the designs' points."""
    unit = draw_unit("sobol", len(axes), CANDIDATES, int(seed) + CANDIDATE_SEED_OFFSET)
    return tuple(dict.fromkeys(sample_points(axes, unit)))


def range_unit(axes: Sequence[Axis], points: Any) -> NDArray[np.float64]:
    """Points (n, d) in the unit cube of the axes' ranges (log10 on a log axis)."""
    X = np.atleast_2d(np.asarray(points, dtype=float))
    cols = []
    for i, a in enumerate(axes):
        if a.log:
            cols.append((np.log10(X[:, i]) - math.log10(a.lo)) / (math.log10(a.hi) - math.log10(a.lo)))
        else:
            cols.append((X[:, i] - a.lo) / (a.hi - a.lo))
    return np.column_stack(cols)


# --------------------------------------------------------------------------- acquisition terms


def expected_feasibility(mu: Any, sigma: Any, threshold: float, epsilon: float = EFF_EPSILON) -> NDArray[np.float64]:
    """Bichon et al. (2008) expected feasibility of ``|g - t| < epsilon sigma`` for g ~ N(mu, sigma^2)."""
    mu, sigma = np.asarray(mu, dtype=float), np.maximum(np.asarray(sigma, dtype=float), 1e-300)
    eps = epsilon * sigma
    z, lo, hi = (threshold - mu) / sigma, (threshold - eps - mu) / sigma, (threshold + eps - mu) / sigma
    return ((mu - threshold) * (2 * norm.cdf(z) - norm.cdf(lo) - norm.cdf(hi))
            - sigma * (2 * norm.pdf(z) - norm.pdf(lo) - norm.pdf(hi))
            + eps * (norm.cdf(hi) - norm.cdf(lo)))


def expected_improvement(mu: Any, sigma: Any, best: float) -> NDArray[np.float64]:
    """Jones, Schonlau & Welch (1998) expected improvement below ``best`` (minimisation)."""
    mu, sigma = np.asarray(mu, dtype=float), np.maximum(np.asarray(sigma, dtype=float), 1e-300)
    z = (best - mu) / sigma
    return np.maximum((best - mu) * norm.cdf(z) + sigma * norm.pdf(z), 0.0)


# --------------------------------------------------------------------------- observations -> surfaces


@dataclass(frozen=True)
class _Table:
    """The observations by resolution, rows in the order of ``points``."""

    points: tuple[Point, ...]
    status: Mapping[str, tuple[str, ...]]
    metrics: Mapping[str, tuple[Mapping[str, float], ...]]


def _table(observed: Sequence[Observation], resolutions: Sequence[str]) -> _Table:
    """Group the observations; ValueError unless every point has exactly one at every resolution."""
    points = tuple(dict.fromkeys(tuple(float(v) for v in o.point) for o in observed))
    by: dict[tuple[Point, str], Observation] = {}
    for o in observed:
        key = (tuple(float(v) for v in o.point), o.resolution)
        if o.resolution not in resolutions:
            raise ValueError(f"observation at {o.point}: resolution {o.resolution!r} is not one of "
                             f"{', '.join(resolutions)}")
        if key in by:
            raise ValueError(f"two observations of {o.point} at {o.resolution}")
        by[key] = o
    for p in points:
        for r in resolutions:
            if (p, r) not in by:
                raise ValueError(f"point {p} has no observation at {r}")
    return _Table(points, {r: tuple(by[p, r].status for p in points) for r in resolutions},
                  {r: tuple(by[p, r].metrics for p in points) for r in resolutions})


def _values(table: _Table, res: str, name: str) -> NDArray[np.float64]:
    out = []
    for m in table.metrics[res]:
        v = m.get(name)
        out.append(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan)
    return np.asarray(out, dtype=float)


def _latent(obj: ObjectiveSettings, y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Measured values in a surface's fitted space (capped at clip, floored and logged on a log surface)."""
    if obj.clip is not None:
        y = np.minimum(y, obj.clip)
    return np.log(np.maximum(y, LOG_FLOOR)) if obj.log else y


@dataclass(frozen=True, eq=False)
class _Fit:
    """Surfaces per resolution and objective, P(stable) classifiers (mask policy) and the incumbent score."""

    surfaces: Mapping[str, Mapping[str, Surface]]
    stability: Mapping[str, Any]
    incumbent: float | None


def _fit(axes: Sequence[Axis], criteria: Criteria, table: _Table) -> _Fit:
    """Fit every needed surface; ValueError (naming it) if one cannot be fitted."""
    space = input_space(axes)
    X = np.asarray(table.points, dtype=float)
    surfaces: dict[str, dict[str, Surface]] = {}
    stability: dict[str, Any] = {}
    for res in criteria.resolutions:
        bad = np.asarray([s != "ok" for s in table.status[res]])
        surfaces[res] = {}
        for name in criteria.fitted:
            obj = criteria.objectives[name]
            y, flags = analysis_targets(_values(table, res, name), bad, obj, criteria.policy)
            spec = SurfaceSpec(name, log=obj.log, clip=obj.clip, diverged_policy=criteria.policy)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    surfaces[res][name] = fit_surface(X, y, spec, diverged=flags, n_restarts=criteria.restarts,
                                                      space=space)
            except ValueError as exc:
                raise ValueError(f"{res} {name} not fitted: {exc}") from None
        stability[res] = None
        if criteria.policy == "mask":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                stability[res] = divergence_classifier(X, bad, space=space)
    return _Fit(surfaces, stability, _incumbent(criteria, table))


def _incumbent(criteria: Criteria, table: _Table) -> float | None:
    """Lowest latent score (mean over resolutions) of the observed points feasible at every resolution."""
    if criteria.score is None:
        return None
    ok = np.ones(len(table.points), dtype=bool)
    scores = []
    for res in criteria.resolutions:
        ok &= np.asarray([s == "ok" for s in table.status[res]])
        for t in criteria.thresholds:
            ok &= t.satisfied(_values(table, res, t.objective))
        scores.append(_latent(criteria.objectives[criteria.score], _values(table, res, criteria.score)))
    mean = np.mean(scores, axis=0)
    ok &= np.isfinite(mean)
    return float(mean[ok].min()) if ok.any() else None


# --------------------------------------------------------------------------- stop-rule state


def _grid(axes: Sequence[Axis], n: int) -> tuple[NDArray[np.float64], ...]:
    """The select grid over the ranges (as mps_opt.analysis.study_analysis.make_grid)."""
    values = [a.range_values(n) for a in axes]
    return tuple(reversed(np.meshgrid(*reversed(values), indexing="ij")))


@dataclass(frozen=True)
class _State:
    """What the stop rule reads of one fit: the uncertain share and the predicted optimum."""

    uncertain_share: float | None
    optimum: Point | None
    note: str | None = None


def _read_state(axes: Sequence[Axis], criteria: Criteria, fit: _Fit) -> _State:
    grid = _grid(axes, criteria.grid)
    pts = grid_points(grid)
    shape = np.shape(grid[0])
    probs, known, masks, scores = {}, {}, {}, {}
    for res in criteria.resolutions:
        by, clf = fit.surfaces[res], fit.stability[res]
        mask = feasible_mask(by, criteria.thresholds, grid)
        if clf is not None:
            mask &= clf.predict_proba_stable(pts).reshape(shape) >= 0.5
        masks[res] = mask
        probs[res] = p_feasible(by, criteria.thresholds, grid, p_stable=clf)
        known[res] = p_feasible(by, criteria.thresholds, grid, p_stable=clf, noise=False)
        if criteria.score is not None:
            scores[res] = by[criteria.score].predict(pts)[0].reshape(shape)
    joint = np.prod(np.stack(list(known.values())), axis=0)  # of the mean surfaces: more runs settle it
    lo, hi = UNCERTAIN_BAND
    share = float(np.mean((joint > lo) & (joint < hi)))
    names = tuple(a.name for a in axes)
    best = choose_optimum(grid, probs, masks, score=scores or None,
                          rule=criteria.rule if scores else "interior", names=names)
    return _State(share, tuple(float(best[n]) for n in names))


def _memo_key(observed: Sequence[Observation]) -> str:
    return repr([(o.point, o.resolution, o.status, sorted(o.metrics.items())) for o in observed])


def _state_of(axes: Sequence[Axis], criteria: Criteria, observed: Sequence[Observation],
              memo: MutableMapping[str, _State] | None) -> tuple[_State, _Fit | None]:
    """State (and fit) of the observations; a state found in ``memo`` is not refitted (its fit is then None)."""
    key = _memo_key(observed)
    if memo is not None and key in memo:
        return memo[key], None
    table = _table(observed, criteria.resolutions)
    try:
        fit = _fit(axes, criteria, table)
    except ValueError as exc:
        state, fit = _State(None, None, f"surfaces not fitted ({exc}); space-filling points"), None
    else:
        state = _read_state(axes, criteria, fit)
    if memo is not None:
        memo[key] = state
    return state, fit


def _prefix(observed: Sequence[Observation], n_points: int) -> list[Observation]:
    """The observations of the first ``n_points`` design points (in order of first appearance)."""
    keep = set(list(dict.fromkeys(tuple(float(v) for v in o.point) for o in observed))[:n_points])
    return [o for o in observed if tuple(float(v) for v in o.point) in keep]


# --------------------------------------------------------------------------- batches


class _Believer:
    """A surface's posterior on the candidates, conditioned on kriging-believer values at picked candidates
    (hyperparameters fixed): the means stay, the variances shrink."""

    def __init__(self, surface: Surface, candidates: NDArray[np.float64]) -> None:
        gp = surface.gp
        self.mu, sd = surface.predict_latent(candidates)
        self.var0 = sd ** 2
        self.unit = surface.space.to_unit(candidates)
        self.kernel = gp.kernel_
        self.scale2 = float(getattr(gp, "_y_train_std", surface.y_scale)) ** 2
        self.V = solve_triangular(gp.L_, self.kernel(gp.X_train_, self.unit), lower=True)
        self.picked: list[int] = []
        self.var = self.var0.copy()
        self.surface = surface

    @property
    def sigma(self) -> NDArray[np.float64]:
        return np.sqrt(self.var)

    def pick(self, index: int) -> None:
        self.picked.append(index)
        S = np.asarray(self.picked)
        k_ss = self.kernel(self.unit[S]) - self.V[:, S].T @ self.V[:, S]  # white noise on the diagonal
        k_xs = self.kernel(self.unit, self.unit[S]) - self.V.T @ self.V[:, S]
        reduction = np.sum(k_xs * cho_solve(cho_factor(k_ss, lower=True), k_xs.T).T, axis=1) * self.scale2
        self.var = np.maximum(self.var0 - reduction, 1e-300)


def _terms(criteria: Criteria, fit: _Fit, believers: Mapping[tuple[str, str], _Believer],
           p_stable: Mapping[str, NDArray[np.float64]]) -> dict[str, NDArray[np.float64]]:
    """Boundary and optimum terms on the candidates, from the believers' current variances."""
    factors: list[NDArray[np.float64]] = []  # P(feasible)'s factors: thresholds, and P(stable) under mask
    eff: list[tuple[int, NDArray[np.float64]]] = []  # (index of its threshold's factor, scaled EFF)
    for res in criteria.resolutions:
        for t in criteria.thresholds:
            b = believers[res, t.objective]
            value = float(np.asarray(b.surface.to_latent(t.value)))
            z = (value - b.mu) / b.sigma
            eff.append((len(factors), expected_feasibility(b.mu, b.sigma, value) / b.surface.y_scale))
            factors.append(norm.cdf(z) if t.op == "<" else norm.sf(z))
        if p_stable.get(res) is not None:
            factors.append(p_stable[res])
    n_c = len(next(iter(believers.values())).mu)
    feasible = np.prod(factors, axis=0) if factors else np.ones(n_c)
    boundary = np.zeros(n_c)
    for i, e in eff:
        others = [f for j, f in enumerate(factors) if j != i]
        boundary = np.maximum(boundary, e * (np.prod(others, axis=0) if others else 1.0))
    optimum = feasible
    if criteria.score is not None and fit.incumbent is not None:
        mus = [believers[r, criteria.score].mu for r in criteria.resolutions]
        var = [believers[r, criteria.score].var for r in criteria.resolutions]
        mean = np.mean(mus, axis=0)
        sigma = np.sqrt(np.sum(var, axis=0)) / len(mus)
        optimum = expected_improvement(mean, sigma, fit.incumbent) * feasible
    return {BOUNDARY: boundary, OPTIMUM: optimum}


def _term_kinds(criteria: Criteria) -> tuple[str, ...]:
    kinds = []
    if criteria.thresholds:
        kinds.append(BOUNDARY)
    if criteria.score is not None and criteria.rule == "best_score":
        kinds.append(OPTIMUM)
    return tuple(kinds) or (SPACE_FILLING,)


def _farthest(unit_candidates: NDArray[np.float64], unit_taken: NDArray[np.float64],
              free: NDArray[np.bool_]) -> int:
    """The free candidate farthest from every taken point (lowest index on ties)."""
    d2 = ((unit_candidates[:, None, :] - unit_taken[None, :, :]) ** 2).sum(axis=2).min(axis=1)
    return int(np.argmax(np.where(free, d2, -np.inf)))


def _choose_batch(axes: Sequence[Axis], criteria: Criteria, fit: _Fit | None, points: Sequence[Point],
                  size: int, first_index: int) -> tuple[tuple[Point, ...], tuple[str, ...], tuple[float, ...]]:
    """``size`` new points: the m-th added point of the design (m = first_index, ...) maximises its term."""
    cands = candidate_points(axes, criteria.seed)
    C = np.asarray(cands, dtype=float)
    unit = range_unit(axes, C)
    taken = set(points)
    free = np.asarray([c not in taken for c in cands])
    taken_unit = [range_unit(axes, np.asarray(points, dtype=float))]
    believers: dict[tuple[str, str], _Believer] = {}
    p_stable: dict[str, NDArray[np.float64]] = {}
    if fit is not None:
        for res in criteria.resolutions:
            for name in criteria.fitted:
                believers[res, name] = _Believer(fit.surfaces[res][name], C)
            clf = fit.stability[res]
            p_stable[res] = None if clf is None else np.asarray(clf.predict_proba_stable(C), dtype=float)
    kinds = _term_kinds(criteria)
    chosen, terms, values = [], [], []
    for k in range(size):
        if not free.any():
            break
        kind = kinds[(first_index + k) % len(kinds)] if fit is not None else SPACE_FILLING
        value = math.nan
        index = -1
        if kind != SPACE_FILLING:
            term = np.where(free, _terms(criteria, fit, believers, p_stable)[kind], -np.inf)
            index = int(np.argmax(term))
            value = float(term[index])
            if not (math.isfinite(value) and value > 0):
                kind, index = SPACE_FILLING, -1
        if kind == SPACE_FILLING:
            index = _farthest(unit, np.vstack(taken_unit), free)
            value = math.nan
        chosen.append(cands[index])
        terms.append(kind)
        values.append(value)
        free[index] = False
        taken_unit.append(unit[index:index + 1])
        for b in believers.values():
            b.pick(index)
    return tuple(chosen), tuple(terms), tuple(values)


# --------------------------------------------------------------------------- the decision


def _move(a: Point | None, b: Point | None, axes: Sequence[Axis]) -> float:
    if a is None or b is None:
        return math.inf
    return float(np.linalg.norm(range_unit(axes, [a]) - range_unit(axes, [b])))


def next_points(axes: Sequence[Axis], settings: AdaptiveSettings, criteria: Criteria,
                observed: Sequence[Observation], memo: MutableMapping[str, Any] | None = None) -> Step:
    """The next batch of design points from the observations so far (every point at every resolution, in the
    order they were run: initial design, then each batch), or an empty batch and the stop reason.

    ``memo`` (optional, any dict kept by the caller) holds the stop-rule state of earlier observation sets so a
    loop does not refit them; the result does not depend on it. BLAS runs on one thread meanwhile: the
    matrices are small (threads only add overhead) and the sums keep one order whatever the machine's cores.
    """
    with threadpool_limits(limits=1):
        return _next_points(axes, settings, criteria, observed, memo)


def _next_points(axes: Sequence[Axis], settings: AdaptiveSettings, criteria: Criteria,
                 observed: Sequence[Observation], memo: MutableMapping[str, Any] | None) -> Step:
    table = _table(observed, criteria.resolutions)
    n, initial = len(table.points), initial_count(settings, len(axes))
    if settings.max_runs < initial:
        raise ValueError(f"study.adaptive.max_runs = {settings.max_runs}: below the initial design's {initial} "
                         "points")
    if n < initial:
        raise ValueError(f"{n} design points observed; the initial design has {initial}")
    memo = {} if memo is None else memo
    key = _memo_key(observed)
    memo.pop(key, None)  # the current state needs its fit
    state, fit = _state_of(axes, criteria, observed, memo)
    states = [state]
    for back in (1, 2):
        size = n - back * settings.batch_size
        if size < initial:
            break
        states.append(_state_of(axes, criteria, _prefix(observed, size), memo)[0])
    moves = tuple(_move(states[i].optimum, states[i + 1].optimum, axes) for i in range(len(states) - 1))

    def step(points=(), terms=(), values=(), stop=None) -> Step:
        return Step(n, tuple(points), tuple(terms), tuple(values), stop, state.uncertain_share, state.optimum,
                    moves, state.note)

    if n >= settings.max_runs:
        return step(stop=f"max_runs: {n} design points run (max_runs = {settings.max_runs})")
    if (state.uncertain_share is not None and state.uncertain_share < settings.uncertain_tolerance
            and len(moves) == 2 and max(moves) < settings.optimum_tolerance):
        return step(stop=f"converged: uncertain share {state.uncertain_share:.4f} < {settings.uncertain_tolerance} "
                         f"and the optimum moved {moves[0]:.4f}, {moves[1]:.4f} < {settings.optimum_tolerance} "
                         "over the last two batches")
    size = min(settings.batch_size, settings.max_runs - n)
    points, terms, values = _choose_batch(axes, criteria, fit, table.points, size, n - initial)
    if not points:
        return step(stop="no candidate points left")
    return step(points, terms, values)
