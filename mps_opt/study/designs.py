"""Study designs, in a registry: where in the input space a study runs (the same points at every resolution).

* ``grid``   full factorial of ``[study.levels]`` (the default), in the order the levels are given;
* ``lhs``    Latin hypercube of ``design_size`` points over ``[study.ranges]`` (scipy.stats.qmc, ``seed``);
* ``sobol``  scrambled Sobol' sequence of ``design_size`` points over ``[study.ranges]`` (``seed``; a power
             of two keeps its balance properties);
* ``points`` the explicit ``study.points`` (columns named by ``study.inputs``, default beta, gamma);
* ``adaptive`` a sequential design over ``[study.ranges]`` (mps_opt.analysis.adaptive): its initial design
             (``adaptive_initial``) is the ranges' ``[study.adaptive] initial_boundary`` points, then its
             ``build``, the scrambled Sobol' design of ``initial_size`` points (``seed``); the sweep then adds
             batches chosen on the response surfaces until its stop rule fires.

Sampled designs are drawn in the unit cube, mapped over each range (log10 for log axes) and rounded to
``SAMPLE_DIGITS`` significant digits, so the run configs, keys and tables read the same values. A new design
is one module with a ``build`` function and one ``DESIGNS`` entry.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from mps_opt.study.axes import Axis

__all__ = ["Design", "DESIGNS", "SAMPLE_DIGITS", "MAX_DESIGN_SIZE", "maximin_subset", "sample_points",
           "draw_unit", "boundary_unit", "adaptive_initial"]

Point = tuple[float, ...]
Build = Callable[[Sequence[Axis], "int | None", "int | None", "Sequence[Point] | None"], tuple[Point, ...]]
SAMPLE_DIGITS = 6
MAX_DESIGN_SIZE = 4096


@dataclass(frozen=True)
class Design:
    """A registered design: the study table it reads (levels, ranges or points), whether it takes
    ``design_size`` and ``seed``, whether response surfaces are fitted over it, its point builder
    ``build(axes, size, seed, given_points)``, and whether it is sequential (takes ``seed`` and the
    ``[study.adaptive]`` table instead of ``design_size``; ``build`` gives its initial space-filling points,
    ``adaptive_initial`` the whole initial design)."""

    name: str
    takes: str
    sized: bool
    fits: bool
    build: Build
    doc: str
    sequential: bool = False

    @property
    def seeded(self) -> bool:
        """True when the design draws its points from ``seed``."""
        return self.sized or self.sequential


def _grid(axes: Sequence[Axis], size: int | None, seed: int | None, given: Sequence[Point] | None) -> tuple[Point, ...]:
    return tuple(itertools.product(*(a.levels for a in axes)))


def _points(axes: Sequence[Axis], size: int | None, seed: int | None,
            given: Sequence[Point] | None) -> tuple[Point, ...]:
    return tuple(tuple(float(v) for v in p) for p in given or ())


def _round(value: float) -> float:
    return float(f"{value:.{SAMPLE_DIGITS}g}")


def sample_points(axes: Sequence[Axis], unit: np.ndarray) -> tuple[Point, ...]:
    """Unit-cube rows (n, d) mapped over each axis' range (log10 on log axes), rounded to SAMPLE_DIGITS
    significant digits and kept inside the range: the values a sampled design runs."""
    unit = np.asarray(unit, dtype=float).reshape(-1, len(axes))
    columns = [a.from_range_unit(unit[:, i]) for i, a in enumerate(axes)]
    return tuple(tuple(min(max(_round(v), a.lo), a.hi) for v, a in zip(row, axes)) for row in zip(*columns))


def _sampled(engine: Callable[[int, int], object]) -> Build:
    def build(axes: Sequence[Axis], size: int | None, seed: int | None,
              given: Sequence[Point] | None) -> tuple[Point, ...]:
        return sample_points(axes, _draw(engine(len(axes), int(seed or 0)), int(size or 0)))
    return build


def _qmc(kind: str, d: int, seed: int) -> object:
    from scipy.stats import qmc

    cls = {"lhs": qmc.LatinHypercube, "sobol": qmc.Sobol}[kind]
    try:
        return cls(d, rng=np.random.default_rng(seed))
    except TypeError:  # scipy < 1.15 names it seed
        return cls(d, seed=np.random.default_rng(seed))


def draw_unit(kind: str, d: int, n: int, seed: int) -> np.ndarray:
    """``n`` points (n, d) of the unit cube from the seeded ``"lhs"`` or ``"sobol"`` (scrambled) engine."""
    return _draw(_qmc(kind, d, seed), n)


def boundary_unit(d: int, kind: str) -> np.ndarray:
    """Boundary points (n, d) of the unit cube in a fixed order: ``"corners"`` its 2^d corners, ``"corners_edges"``
    those, then the midpoints of its d 2^(d-1) edges (axis by axis), ``"none"`` none."""
    rows = [] if kind == "none" else [list(c) for c in itertools.product((0.0, 1.0), repeat=d)]
    if kind == "corners_edges":
        for i in range(d):
            rows += [[*rest[:i], 0.5, *rest[i:]] for rest in itertools.product((0.0, 1.0), repeat=d - 1)]
    return np.asarray(rows, dtype=float).reshape(-1, d)


def adaptive_initial(axes: Sequence[Axis], size: int, seed: int | None, boundary: str) -> tuple[Point, ...]:
    """The adaptive design's initial points: the ranges' ``boundary`` points (a corner is a range's ends, a
    midpoint the geometric mean on a log axis), then the first ``size`` of its Sobol' points not among them.
    A fixed order, so a resumed study replays the same decisions."""
    edge = sample_points(axes, boundary_unit(len(axes), boundary))
    taken = set(edge)
    sobol = DESIGNS["adaptive"].build(axes, size + len(edge), seed, None)  # first ``size``: the sobol design
    return edge + tuple(p for p in sobol if p not in taken)[:size]


def _draw(engine: object, n: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Sobol' with n not a power of two: documented above
        return np.asarray(engine.random(n), dtype=float)


DESIGNS: Mapping[str, Design] = MappingProxyType({
    "grid": Design("grid", "levels", False, True, _grid, "full factorial of [study.levels]"),
    "lhs": Design("lhs", "ranges", True, True, _sampled(lambda d, s: _qmc("lhs", d, s)),
                  "Latin hypercube over [study.ranges]"),
    "sobol": Design("sobol", "ranges", True, True, _sampled(lambda d, s: _qmc("sobol", d, s)),
                    "scrambled Sobol' points over [study.ranges]"),
    "points": Design("points", "points", False, False, _points, "the explicit study.points"),
    "adaptive": Design("adaptive", "ranges", False, True, _sampled(lambda d, s: _qmc("sobol", d, s)),
                       "sequential design over [study.ranges]: initial boundary and Sobol' points, then batches "
                       "chosen on the surfaces (mps_opt.analysis.adaptive)", sequential=True),
})
"""Design name -> Design; read-only."""


def maximin_subset(unit_points: np.ndarray, k: int) -> list[int]:
    """Indices of k points spread over the unit cube: greedy maximin from the point nearest the centre
    (each next point the farthest from those chosen; ties by lowest index, so deterministic)."""
    U = np.asarray(unit_points, dtype=float)
    chosen = [int(np.argmin(((U - 0.5) ** 2).sum(axis=1)))]
    dist = ((U - U[chosen[0]]) ** 2).sum(axis=1)
    while len(chosen) < min(k, len(U)):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, ((U - U[nxt]) ** 2).sum(axis=1))
    return chosen
