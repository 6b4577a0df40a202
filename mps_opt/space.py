"""The input space of a response surface: named inputs, each with the interval (its *domain*) that maps to
[0, 1], linearly or in log10. Surfaces are fitted in the unit cube, so one set of GP length-scale bounds
(mps_opt.analysis.surrogate.LENGTH_SCALE_BOUNDS, in domain units) fits every study, whatever the inputs' units.

A domain of [0, 1] on a linear input is the identity map (x - 0) / (1 - 0) = x, exactly in floating point:
the (beta, gamma) studies fit on the raw values, as they always did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["InputSpace", "default_names"]


def default_names(dim: int) -> tuple[str, ...]:
    """Input names when none are given: ("beta", "gamma") for two inputs (the original study), else x0, x1, ..."""
    return ("beta", "gamma") if dim == 2 else tuple(f"x{i}" for i in range(dim))


@dataclass(frozen=True)
class InputSpace:
    """Names (column order of X), domain ``[lo, hi]`` per input (input units) and whether it maps in log10."""

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    log: tuple[bool, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if n < 1 or not (len(self.lo) == len(self.hi) == len(self.log) == n):
            raise ValueError(f"input space: {n} names but {len(self.lo)} lo, {len(self.hi)} hi, {len(self.log)} log")
        if len(set(self.names)) != n:
            raise ValueError(f"input space: repeated names in {self.names}")
        for name, lo, hi, log in zip(self.names, self.lo, self.hi, self.log):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"input {name}: domain [{lo}, {hi}] must be finite with lo < hi")
            if log and lo <= 0:
                raise ValueError(f"input {name}: a log domain needs lo > 0, got [{lo}, {hi}]")

    @classmethod
    def unit(cls, names: tuple[str, ...]) -> InputSpace:
        """Identity space: every input already lives on [0, 1]."""
        d = len(names)
        return cls(tuple(names), (0.0,) * d, (1.0,) * d, (False,) * d)

    @property
    def dim(self) -> int:
        """Number of inputs."""
        return len(self.names)

    def _bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        log = np.asarray(self.log, dtype=bool)
        lo = np.where(log, np.log10(np.where(log, self.lo, 1.0)), self.lo)
        hi = np.where(log, np.log10(np.where(log, self.hi, 1.0)), self.hi)
        return lo, hi, log

    def to_unit(self, X: ArrayLike) -> NDArray[np.float64]:
        """Input values (n, d) to unit-cube coordinates (n, d); log inputs <= 0 map to -inf / NaN."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.dim:
            raise ValueError(f"X has {X.shape[1]} columns, the input space {self.dim} ({', '.join(self.names)})")
        lo, hi, log = self._bounds()
        if log.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                X = np.where(log, np.log10(np.where(log, X, 1.0)), X)
        return (X - lo) / (hi - lo)

    def from_unit(self, U: ArrayLike) -> NDArray[np.float64]:
        """Unit-cube coordinates (n, d) back to input values."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        lo, hi, log = self._bounds()
        X = lo + U * (hi - lo)
        return np.where(log, 10.0 ** X, X)
