"""``[study.adaptive]``: the initial design, budget and stop tolerances of an adaptive design, validated once
(the error names the field and its allowed range).

    [study.adaptive]
    initial_size = 10          # initial scrambled Sobol' points (default 4 d + 2: 10 for two inputs)
    initial_boundary = "corners_edges"  # boundary points of the ranges before those (default by d, below)
    batch_size = 2             # points added per batch (default 2)
    max_runs = 30              # design points in all, initial ones included (default 15 d); each runs at every dh
    uncertain_tolerance = 0.01 # stop when less than this share of the evaluation grid has 0.05 < P(feasible) < 0.95
                               # (P of the mean surfaces: the runs' own scatter left out)
    optimum_tolerance = 0.02   # ... and the predicted optimum moved less than this over each of two batches

``initial_boundary`` adds boundary points of the ranges' hypercube before the Sobol' points: ``"none"``, the
2^d ``"corners"`` (at most 4 inputs) or ``"corners_edges"``, the corners and the d 2^(d-1) edge midpoints (at
most 3 inputs; 4 + 4 for two). The default is ``"corners_edges"`` for d <= 2, ``"corners"`` for d = 3, ``"none"``
above: a space-filling start has no point on the range's edges, where the optimum and feasibility boundaries of
stabilisation-parameter studies sit. The initial design is then ``initial_count`` points: the boundary ones
first, then the Sobol' ones (18 for two inputs by default), and ``max_runs`` counts them all.

The batch size is a study setting, not the worker count, so the points (hence the run keys) do not depend on
the machine a study runs on. ``optimum_tolerance`` is a Euclidean distance in the unit cube of the ranges (each
range mapped to [0, 1], log10 on a log axis).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from mps_opt.study.fields import StudyError, check_keys, integer, number, string

__all__ = ["AdaptiveSettings", "parse_adaptive", "default_initial_size", "default_max_runs",
           "default_initial_boundary", "boundary_count", "initial_count", "INITIAL_BOUNDARIES", "MAX_BATCH",
           "MAX_ADAPTIVE_RUNS"]

MAX_BATCH = 64
"""Most points per batch."""
MAX_ADAPTIVE_RUNS = 1024
"""Most design points of an adaptive design (every batch refits the surfaces on all of them)."""
INITIAL_BOUNDARIES = ("none", "corners", "corners_edges")
"""Allowed ``initial_boundary`` values."""
_MOST_INPUTS = {"corners": 4, "corners_edges": 3}
"""Most inputs a boundary start is allowed for (16 corners; 8 corners + 12 edge midpoints)."""
_KEYS = ("initial_size", "initial_boundary", "batch_size", "max_runs", "uncertain_tolerance", "optimum_tolerance")
_WHERE = "study.adaptive"


def default_initial_size(n_inputs: int) -> int:
    """4 d + 2 initial points (10 for two inputs): enough for a first Matern fit of each surface."""
    return 4 * n_inputs + 2


def default_max_runs(n_inputs: int) -> int:
    """15 d design points in all (30 for two inputs)."""
    return 15 * n_inputs


def default_initial_boundary(n_inputs: int) -> str:
    """Corners and edge midpoints for d <= 2, corners for d = 3, none above: the optimum and feasibility
    boundaries of stabilisation-parameter studies sit on the range's edges, where Sobol' points never fall."""
    return "corners_edges" if n_inputs <= 2 else "corners" if n_inputs == 3 else "none"


def boundary_count(kind: str, n_inputs: int) -> int:
    """Boundary points of ``kind`` for ``n_inputs`` inputs: 0, 2^d corners, or those and d 2^(d-1) edge
    midpoints; StudyError for more inputs than the kind allows."""
    most = _MOST_INPUTS.get(kind)
    if most is not None and n_inputs > most:
        limits = ", ".join(f"{k!r} for at most {v} inputs" for k, v in _MOST_INPUTS.items())
        raise StudyError(f"{_WHERE}.initial_boundary = {kind!r}: the study has {n_inputs} inputs; allowed "
                         f"{limits}, 'none' for any")
    corners = 0 if kind == "none" else 2 ** n_inputs
    return corners + (n_inputs * 2 ** (n_inputs - 1) if kind == "corners_edges" else 0)


def initial_count(settings: AdaptiveSettings, n_inputs: int) -> int:
    """Points of the initial design: the boundary points, then ``initial_size`` Sobol' points."""
    return boundary_count(settings.initial_boundary, n_inputs) + settings.initial_size


@dataclass(frozen=True)
class AdaptiveSettings:
    """Budget and stop tolerances of an adaptive design; checked on construction (StudyError names the field).
    The defaults are those of two inputs; the checks that need the number of inputs (``initial_boundary``
    allowed, ``max_runs`` >= the whole initial design) are parse_adaptive's."""

    initial_size: int = 10
    initial_boundary: str = "corners_edges"
    batch_size: int = 2
    max_runs: int = 30
    uncertain_tolerance: float = 0.01
    optimum_tolerance: float = 0.02

    def __post_init__(self) -> None:
        integer(self.initial_size, f"{_WHERE}.initial_size", 3, MAX_ADAPTIVE_RUNS)
        string(self.initial_boundary, f"{_WHERE}.initial_boundary", INITIAL_BOUNDARIES)
        integer(self.batch_size, f"{_WHERE}.batch_size", 1, MAX_BATCH)
        integer(self.max_runs, f"{_WHERE}.max_runs", self.initial_size, MAX_ADAPTIVE_RUNS)
        _fraction(self.uncertain_tolerance, f"{_WHERE}.uncertain_tolerance")
        _fraction(self.optimum_tolerance, f"{_WHERE}.optimum_tolerance")

    def to_dict(self) -> dict[str, Any]:
        """The ``[study.adaptive]`` table that parses back to these settings."""
        return {k: getattr(self, k) for k in _KEYS}


def _fraction(value: Any, where: str) -> float:
    value = number(value, where)
    if not 0.0 < value < 1.0:
        raise StudyError(f"{where} = {value!r}: allowed in (0, 1)")
    return value


def parse_adaptive(raw: Mapping[str, Any], n_inputs: int) -> AdaptiveSettings:
    """``[study.adaptive]`` of a study with ``n_inputs`` inputs, defaults filled in."""
    check_keys(raw, _KEYS, _WHERE)
    boundary = string(raw.get("initial_boundary", default_initial_boundary(n_inputs)),
                      f"{_WHERE}.initial_boundary", INITIAL_BOUNDARIES)
    extra = boundary_count(boundary, n_inputs)
    initial = raw.get("initial_size", default_initial_size(n_inputs))
    if "initial_size" in raw:
        integer(initial, f"{_WHERE}.initial_size", max(3, n_inputs + 1), MAX_ADAPTIVE_RUNS - extra)
    max_runs = raw.get("max_runs", max(default_max_runs(n_inputs), initial + extra))
    integer(max_runs, f"{_WHERE}.max_runs", initial + extra, MAX_ADAPTIVE_RUNS)  # the whole initial design
    return AdaptiveSettings(
        initial_size=initial, initial_boundary=boundary, batch_size=raw.get("batch_size", 2), max_runs=max_runs,
        uncertain_tolerance=raw.get("uncertain_tolerance", 0.01),
        optimum_tolerance=raw.get("optimum_tolerance", 0.02))
