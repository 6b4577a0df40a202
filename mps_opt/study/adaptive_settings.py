"""``[study.adaptive]``: the budget and stop tolerances of an adaptive design, validated once (the error names
the field and its allowed range).

    [study.adaptive]
    initial_size = 10          # initial scrambled Sobol' points (default 4 d + 2: 10 for two inputs)
    batch_size = 2             # points added per batch (default 2)
    max_runs = 30              # design points in all, initial ones included (default 15 d); each runs at every dh
    uncertain_tolerance = 0.02 # stop when less than this share of the evaluation grid has 0.05 < P(feasible) < 0.95
    optimum_tolerance = 0.02   # ... and the predicted optimum moved less than this over each of two batches

The batch size is a study setting, not the worker count, so the points (hence the run keys) do not depend on
the machine a study runs on. ``optimum_tolerance`` is a Euclidean distance in the unit cube of the ranges (each
range mapped to [0, 1], log10 on a log axis).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from mps_opt.study.fields import StudyError, check_keys, integer, number

__all__ = ["AdaptiveSettings", "parse_adaptive", "default_initial_size", "default_max_runs", "MAX_BATCH",
           "MAX_ADAPTIVE_RUNS"]

MAX_BATCH = 64
"""Most points per batch."""
MAX_ADAPTIVE_RUNS = 1024
"""Most design points of an adaptive design (every batch refits the surfaces on all of them)."""
_KEYS = ("initial_size", "batch_size", "max_runs", "uncertain_tolerance", "optimum_tolerance")
_WHERE = "study.adaptive"


def default_initial_size(n_inputs: int) -> int:
    """4 d + 2 initial points (10 for two inputs): enough for a first Matern fit of each surface."""
    return 4 * n_inputs + 2


def default_max_runs(n_inputs: int) -> int:
    """15 d design points in all (30 for two inputs)."""
    return 15 * n_inputs


@dataclass(frozen=True)
class AdaptiveSettings:
    """Budget and stop tolerances of an adaptive design; checked on construction (StudyError names the field)."""

    initial_size: int = 10
    batch_size: int = 2
    max_runs: int = 30
    uncertain_tolerance: float = 0.02
    optimum_tolerance: float = 0.02

    def __post_init__(self) -> None:
        integer(self.initial_size, f"{_WHERE}.initial_size", 3, MAX_ADAPTIVE_RUNS)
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
    initial = raw.get("initial_size", default_initial_size(n_inputs))
    if "initial_size" in raw:
        integer(initial, f"{_WHERE}.initial_size", max(3, n_inputs + 1), MAX_ADAPTIVE_RUNS)
    max_runs = raw.get("max_runs", max(default_max_runs(n_inputs), initial if isinstance(initial, int) else 0))
    return AdaptiveSettings(
        initial_size=initial, batch_size=raw.get("batch_size", 2), max_runs=max_runs,
        uncertain_tolerance=raw.get("uncertain_tolerance", 0.02),
        optimum_tolerance=raw.get("optimum_tolerance", 0.02))
