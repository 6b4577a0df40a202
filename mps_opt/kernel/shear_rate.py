"""Shear rate γ̇ = sqrt(2 D:D), D = sym(∇u), from the moment-matrix-corrected MPS velocity gradient (numba).

The velocity gradient of particle i is, per component u_k,

    ∇u_k,i = C_i⁻¹ Σ_j w_ij (u_k,j − u_k,i) r_ij/|r_ij|²,   C_i = Σ_j w_ij r_ij r_ijᵀ/|r_ij|²,

the gradient correction of Khayyer & Gotoh (J. Comput. Phys. 230 (2011) 3093, sec. 2.4) that
`operators.pressure_gradient` applies: exact for a linear velocity field on any particle distribution whose
C_i is invertible; where C_i is near singular it falls back to the plain MPS factor d/n0 (Koshizuka & Oka 1996).
Every neighbour type enters with its own velocity (walls and dummies with their prescribed one: no slip).

Periodic boxes: `period` (m, one entry per axis, 0 = not periodic) applies the minimum-image convention to
r_ij, for lists that hold periodic pairs (tests build them with scipy's cKDTree(boxsize=...)); the kernel's own
lists are not periodic and pass zeros."""
from __future__ import annotations

import numba as nb
import numpy as np

from .operators import ZERO_MOMENT, add_moment, solve_moment
from .particles import FLUID
from .weights import components, wrap_difference


@nb.njit(cache=True, inline="always")
def periodic_offset(pos, i, j, period):
    """(dx, dy, dz, |r_ij|²) of r_ij = r_j − r_i under the minimum image of `period` (m); dz = 0 in 2D."""
    dx = wrap_difference(pos[j, 0] - pos[i, 0], period[0])
    dy = wrap_difference(pos[j, 1] - pos[i, 1], period[1])
    dz = wrap_difference(pos[j, 2] - pos[i, 2], period[2]) if pos.shape[1] == 3 else 0.0
    return dx, dy, dz, dx * dx + dy * dy + dz * dz


def no_period(dim: int) -> np.ndarray:
    """The `period` argument of a box that is periodic along no axis."""
    return np.zeros(dim)


@nb.njit(cache=True, inline="always")
def _gradient_row(m, ax, ay, az, dim, n0):
    """C⁻¹ a where C is invertible, else (d/n0) a."""
    gx, gy, gz, ok = solve_moment(m, ax, ay, az, dim)
    if not ok:
        f = dim / n0
        gx, gy, gz = f * ax, f * ay, f * az
    return gx, gy, gz


@nb.njit(cache=True, parallel=True)
def velocity_gradient(pos, vel, ptype, ns, ni, re, n0, period):
    """∇u of every fluid particle as (N, ncomp, dim), G[i, k, l] = ∂u_k/∂x_l (1/s); zero for the others. vel has
    ncomp = dim columns, or 3 in 2D: the third is a 2.5D section's swirl w, normal to the plane."""
    n, dim = pos.shape
    ncomp = vel.shape[1]
    out = np.zeros((n, ncomp, dim))
    re2 = re * re
    for i in nb.prange(n):
        if ptype[i] != FLUID:
            continue
        ux, uy, uz = components(vel, i)
        mom = ZERO_MOMENT
        a00 = a01 = a02 = a10 = a11 = a12 = a20 = a21 = a22 = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = periodic_offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            w = (re / np.sqrt(d2) - 1.0) / d2
            mom = add_moment(mom, w, dx, dy, dz)
            vx, vy, vz = components(vel, j)
            fx, fy, fz = w * (vx - ux), w * (vy - uy), w * (vz - uz)
            a00 += fx * dx
            a01 += fx * dy
            a02 += fx * dz
            a10 += fy * dx
            a11 += fy * dy
            a12 += fy * dz
            a20 += fz * dx
            a21 += fz * dy
            a22 += fz * dz
        g = _gradient_row(mom, a00, a01, a02, dim, n0)
        for c in range(dim):
            out[i, 0, c] = g[c]
        g = _gradient_row(mom, a10, a11, a12, dim, n0)
        for c in range(dim):
            out[i, 1, c] = g[c]
        if ncomp == 3:
            g = _gradient_row(mom, a20, a21, a22, dim, n0)
            for c in range(dim):
                out[i, 2, c] = g[c]
    return out


@nb.njit(cache=True, parallel=True)
def shear_rate_of_gradient(grad):
    """γ̇ = sqrt(2 D:D), D = (G + Gᵀ)/2, per particle from (N, ncomp, dim) velocity gradients (1/s).

    Simple shear u_x = γ y gives γ̇ = |γ|; this is the second invariant the rheology laws are written in
    (Papanastasiou 1987). The trace is kept: for the nearly incompressible MPS flow it is small, and the
    laws are stated for incompressible fluids. A 2.5D section's gradient (ncomp = 3 > dim = 2) is the 3 x 3 one
    whose derivatives normal to the plane are zero (w is the same all round), so 2 D:D gains |∇w|²; its
    curvature term (−w/r of r ∂(w/r)/∂r) is dropped: the section is a thin gap, w/r ≪ |∇w|."""
    n, ncomp, dim = grad.shape
    out = np.empty(n)
    for i in nb.prange(n):
        s = 0.0
        for k in range(ncomp):
            for l in range(ncomp):
                gkl = grad[i, k, l] if l < dim else 0.0
                glk = grad[i, l, k] if k < dim else 0.0
                d = 0.5 * (gkl + glk)
                s += d * d
        out[i] = np.sqrt(2.0 * s)
    return out


def shear_rate(pos, vel, ptype, ns, ni, re, n0, period=None) -> np.ndarray:
    """γ̇ (1/s) of every fluid particle (0 for walls and dummies): `velocity_gradient` with radius re (m) and
    the lattice n0 of that radius (fallback d/n0), then `shear_rate_of_gradient`; vel (N, ncomp) as there."""
    if period is None:
        period = no_period(pos.shape[1])
    period = np.ascontiguousarray(period, dtype=np.float64)
    return shear_rate_of_gradient(velocity_gradient(pos, vel, ptype, ns, ni, re, n0, period))

