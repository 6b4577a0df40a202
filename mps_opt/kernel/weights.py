"""MPS weight function and perfect-lattice constants n0, lambda (Koshizuka & Oka 1996, eq. 4-6).

The constants are computed from the same lattice the scenes build, so a particle deep in still fluid
sees exactly n = n0 and the Laplacian of x^2 is exactly 2 (regression-tested against mps-notes.md)."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def weight(r: float, re: float) -> float:
    """w(r) = re/r - 1 for 0 < r < re, else 0 (dimensionless)."""
    if r <= 0.0 or r >= re:
        return 0.0
    return re / r - 1.0


@nb.njit(cache=True, inline="always")
def wrap_difference(d, length):
    """Minimum image of a coordinate difference d for a period `length` (m; no change when length <= 0)."""
    if length > 0.0:
        d -= length * np.floor(d / length + 0.5)
    return d


@nb.njit(cache=True, inline="always")
def minimum_image(d, period, k):
    """Coordinate difference d (m) along axis k under the minimum image of `period` (m per axis, 0 = not
    periodic); None (the default everywhere) compiles to no code at all."""
    if period is None:
        return d
    return wrap_difference(d, period[k])


@nb.njit(cache=True, inline="always")
def offset(pos, i, j, period=None):
    """(dx, dy, dz, |r_ij|^2) of r_ij = r_j - r_i (m, m^2); dz = 0 in 2D; minimum image along the periodic axes of
    `period` (m per axis, 0 = not periodic; None = none, at no cost: measured 41.4 against 42.0 ms per 6 M pairs).

    Returned as scalars, not an array: a small array allocated per particle inside a hot loop costs more than
    the neighbour sum itself (measured: the corrected pressure gradient 0.226 -> 0.102 us per particle)."""
    dx = minimum_image(pos[j, 0] - pos[i, 0], period, 0)
    dy = minimum_image(pos[j, 1] - pos[i, 1], period, 1)
    dz = minimum_image(pos[j, 2] - pos[i, 2], period, 2) if pos.shape[1] == 3 else 0.0
    return dx, dy, dz, dx * dx + dy * dy + dz * dz


@nb.njit(cache=True, inline="always")
def components(v, i):
    """Row i of an (N, dim) array as (x, y, z) scalars, z = 0 in 2D."""
    return v[i, 0], v[i, 1], (v[i, 2] if v.shape[1] == 3 else 0.0)


@nb.njit(cache=True, inline="always")
def dist2(pos, i, j, period=None) -> float:
    """|r_j - r_i|^2 (m^2) for rows i, j of a (N, dim) position array (minimum image of `period`, see offset)."""
    return offset(pos, i, j, period)[3]


@dataclass(frozen=True)
class LatticeConstants:
    """n0 (sum of weights), lambda (sum r^2 w / sum w, in m^2) and neighbour count for one radius."""

    re: float
    n0: float
    lam: float
    neighbours: int
    projection_gain: float = 1.0



def lattice_offsets(reach: int, dim: int) -> np.ndarray:
    """All integer lattice offsets in [-reach, reach]^dim except the origin, shape (M, dim)."""
    axes = [np.arange(-reach, reach + 1)] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    return grid[np.any(grid != 0, axis=1)].astype(np.float64)


@lru_cache(maxsize=64)
def lattice_constants(re_over_l0: float, dim: int, l0: float = 1.0) -> LatticeConstants:
    """n0, lambda and neighbour count on the square (2D) / cubic (3D) lattice of spacing l0.

    projection_gain = sum_j (re/r_j) / (d n0): the long-wave ratio between the number-density change that a
    pressure-gradient correction actually produces, (1/n0) sum_j w'(r_j) r_ij.(dr_j - dr_i), and the change
    the lambda-Laplacian PPE assumes (derivation in docs/kernel.md; 1.4175 in 2D at re = 2.1 l0)."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    offs = lattice_offsets(int(np.ceil(re_over_l0)) + 1, dim) * l0
    r = np.sqrt((offs**2).sum(axis=1))
    re = re_over_l0 * l0
    inside = r < re
    w = re / r[inside] - 1.0
    n0 = float(w.sum())
    lam = float((r[inside] ** 2 * w).sum() / n0)
    gain = float((re / r[inside]).sum() / (dim * n0))
    return LatticeConstants(re=re, n0=n0, lam=lam, neighbours=int(inside.sum()), projection_gain=gain)
