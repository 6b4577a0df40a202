"""Particle shifting: move fluid particles down the gradient of particle concentration.

delta r_i = -C l0^2 <grad C>_i with <grad C>_i = (d/n0) sum_j r_ij w_ij / |r_ij|^2 (the MPS gradient of a
unit field without the i-term), i.e. Fickian shifting (Lind et al. 2012, J. Comput. Phys. 231:1499) in MPS
form. Particles next to the free surface keep only the tangential part of the shift (normal taken from the
concentration gradient itself), so the surface is not pushed outwards; surface particles do not move."""
from __future__ import annotations

import numba as nb
import numpy as np

from .particles import FLUID
from .weights import offset


@nb.njit(cache=True, parallel=True)
def shift_displacement(pos, ptype, dirichlet, ns, ni, re, n0, coefficient, l0, max_fraction, period=None):
    """Shift vector (m) per fluid particle, capped at max_fraction * l0; zero for surface particles."""
    n, dim = pos.shape
    out = np.zeros((n, dim))
    re2 = re * re
    for i in nb.prange(n):
        if ptype[i] != FLUID or dirichlet[i]:
            continue
        gx = gy = gz = 0.0
        ax = ay = az = 0.0
        near_surface = False
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            r = np.sqrt(d2)
            w = re / r - 1.0
            if dirichlet[j] and ptype[j] == FLUID:
                near_surface = True
            gx += w / d2 * dx
            gy += w / d2 * dy
            gz += w / d2 * dz
            ax += w / r * dx
            ay += w / r * dy
            az += w / r * dz
        c = dim / n0
        gx *= c
        gy *= c
        gz *= c
        if near_surface:
            # near the surface g is dominated by the missing neighbours outside: drop its component
            # along the surface normal (direction of the one-sided weight sum a), keep the tangential part
            an = np.sqrt(ax * ax + ay * ay + az * az)
            if an > 0.0:
                ax /= an
                ay /= an
                az /= an
                gn = gx * ax + gy * ay + gz * az
                gx -= gn * ax
                gy -= gn * ay
                gz -= gn * az
        f = -coefficient * l0 * l0
        sx, sy, sz = f * gx, f * gy, f * gz
        s = np.sqrt(sx * sx + sy * sy + sz * sz)
        cap = max_fraction * l0
        if s > cap:
            sx *= cap / s
            sy *= cap / s
            sz *= cap / s
        out[i, 0] = sx
        out[i, 1] = sy
        if dim == 3:
            out[i, 2] = sz
    return out
