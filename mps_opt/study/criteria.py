"""What a study's [filter] and [select] tables may say: acceptance thresholds and the optimum rules.

Parsed when the study file is read (mps_opt.study.settings), applied by the selection on the response
surfaces (mps_opt.analysis.select); kept here so the study layer validates them without importing the analysis.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Op", "Threshold", "parse_thresholds", "OPTIMUM_RULES"]

Op = Literal["<", ">"]

#: How choose_optimum picks among the points feasible at every resolution (mps_opt.analysis.select).
OPTIMUM_RULES = ("interior", "best_score")

_THRESHOLD_RE = re.compile(r"^\s*(?P<op>[<>=!]+)\s*(?P<value>\S+)\s*$")


@dataclass(frozen=True)
class Threshold:
    """One acceptance criterion `objective op value`, value in objective units."""

    objective: str
    op: Op
    value: float

    def __post_init__(self) -> None:
        if self.op not in ("<", ">"):
            raise ValueError(f"{self.objective}: threshold op must be '<' or '>', got {self.op!r}")
        if not np.isfinite(self.value):
            raise ValueError(f"{self.objective}: threshold value must be finite: {self.value!r}")

    def satisfied(self, y: ArrayLike) -> NDArray[np.bool_]:
        """Elementwise test of the criterion (NaN is never satisfied)."""
        y = np.asarray(y, dtype=float)
        return y < self.value if self.op == "<" else y > self.value


def parse_thresholds(mapping: Mapping[str, str | tuple[str, float]]) -> tuple[Threshold, ...]:
    """Parse {"max_velocity": "< 0.5", ...} (or ("<", 0.5) tuples) into Thresholds."""
    return tuple(_parse_one(key, spec) for key, spec in mapping.items())


def _parse_one(key: str, spec: str | tuple[str, float]) -> Threshold:
    """Parse one threshold entry; ValueError names the key on a bad op or value."""
    if isinstance(spec, str):
        match = _THRESHOLD_RE.match(spec)
        if match is None:
            raise ValueError(f"threshold {key!r}: expected '< value' or '> value', got {spec!r}")
        op, raw = match.group("op"), match.group("value")
    elif isinstance(spec, Sequence) and len(spec) == 2:
        op, raw = spec
    else:
        raise ValueError(f"threshold {key!r}: expected '< value' or '> value', got {spec!r}")
    if op not in ("<", ">"):
        raise ValueError(f"threshold {key!r}: op must be '<' or '>', got {op!r}")
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise ValueError(f"threshold {key!r}: value {raw!r} is not a number") from None
    if not np.isfinite(value):
        raise ValueError(f"threshold {key!r}: value {raw!r} is not finite")
    return Threshold(key, op, value)
