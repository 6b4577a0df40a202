"""Fluid volume from the particle number density: V = sum over fluid particles of (n0 / n_i) l0^d.

A particle of a lattice of spacing l0 stands for l0^d of fluid; compressed, its neighbours come closer, n_i rises
above the lattice value n0 and it stands for less. So the volume follows the fluid's compression, which a
particle count x l0^d cannot see (that count is constant by construction).

The ratio is capped at 1 by default: a particle at the free surface has n_i < n0 because the surface cuts its
kernel off, not because it has expanded, and uncapped the surface row alone reads 0.47 l0 too deep (measured on
the lattice: +2.4 % on a 20-layer 2D tank, +1.2 % on 40 layers, +3.4 % on a 10-layer 3D tank; MPS clips
p < 0, so the fluid has no state that is really expanded). `cap=False` gives the plain formula.

The number density responds to a uniform compression by a factor s more strongly than the volume does in 2D:
n0/n = 1 - 2.83 (1 - s) at re = 2.1 l0 where s^2 = 1 - 2 (1 - s), i.e. by the lattice projection gain 1.42 (3D:
1.07; kernel.weights.lattice_constants). A 2D compression then reads 1.42 times too large (s = 0.98: 0.945
instead of 0.960); in 3D it is within 0.3 % for s >= 0.95 (tests/test_fluid_volume.py)."""
from __future__ import annotations

import numpy as np


def number_density_all(pos: np.ndarray, re: float, period=None) -> np.ndarray:
    """n_i = sum_j w(r_ij) over every particle (fluid, wall, dummy), kernel radius re (m); the kernel's own
    operator on a fresh neighbour list (numba); period (m per axis, 0 = not periodic) as the kernel's."""
    from ..kernel.neighbours import build_neighbour_list
    from ..kernel.operators import number_density

    pos = np.ascontiguousarray(pos, dtype=np.float64)
    if period is not None:
        period = np.asarray(period, dtype=np.float64)
    ns, ni = build_neighbour_list(pos, re, period)
    return number_density(pos, ns, ni, re, period)


def particle_volumes(n: np.ndarray, fluid: np.ndarray, n0: float, l0: float, dim: int,
                     cap: bool = True) -> np.ndarray:
    """Volume (m^3; m^2 in 2D) each fluid particle stands for, (n0/n_i) l0^d, capped at l0^d (module docstring);
    0 for every other particle. An isolated fluid particle (n_i = 0, a droplet) counts l0^d when capped and 0
    uncapped (where its ratio is infinite)."""
    out = np.zeros(n.shape[0])
    f = fluid & (n > 0.0)
    ratio = n0 / n[f]
    out[f] = (np.minimum(ratio, 1.0) if cap else ratio) * l0**dim
    if cap:
        out[fluid & ~(n > 0.0)] = l0**dim
    return out


def fluid_volume(pos: np.ndarray, fluid: np.ndarray, re: float, n0: float, l0: float, inside=None,
                 cap: bool = True) -> float:
    """V = sum over the fluid particles (within `inside`, a boolean mask, if given) of (n0/n_i) l0^d (m^d).

    pos: every particle (walls count in n_i); re: number-density radius (m); n0: its lattice value."""
    dim = pos.shape[1]
    v = particle_volumes(number_density_all(pos, re), fluid, n0, l0, dim, cap)
    return float(v[inside].sum() if inside is not None else v.sum())
