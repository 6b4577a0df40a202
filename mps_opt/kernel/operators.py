"""MPS particle operators over a CSR Verlet list (Koshizuka & Oka 1996; Koshizuka 2005, ch. 2).

Every function is pure (writes only its own outputs), loops particles with `prange` and sums each
particle's neighbours in list order, so results do not depend on the thread count. Distances are
recomputed from the given positions; each operator applies its own radius re (m)."""
from __future__ import annotations

import numba as nb
import numpy as np

from .particles import DUMMY, FLUID
from .weights import components, dist2, offset, weight


@nb.njit(cache=True, parallel=True)
def number_density(pos, ns, ni, re, period=None):
    """n_i = sum_j w(|r_ij|) over every particle type (fluid, wall, dummy); dimensionless."""
    n, dim = pos.shape
    out = np.zeros(n)
    for i in nb.prange(n):
        s = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            d2 = dist2(pos, i, j, period)
            s += weight(np.sqrt(d2), re)
        out[i] = s
    return out


@nb.njit(cache=True, parallel=True)
def viscosity_gravity(pos, vel, ptype, ns, ni, re_lap, lap_coef, nu, gravity, dt, body_accel, re_n, period=None):
    """Predicted velocity u* = u + dt (nu <lap u> + g + a_body) for fluid (walls keep their velocity), and in
    the same pass the number density n at these positions with radius re_n (every particle).

    lap_coef = 2d/(lambda n0) for radius re_lap (1/m^2); walls and dummies enter with their own
    (prescribed) velocity, which gives the no-slip condition. body_accel (N, dim) in m/s^2."""
    n, dim = pos.shape
    out = vel.copy()
    dens = np.zeros(n)
    re2 = re_lap * re_lap
    gx, gy, gz = gravity[0], gravity[1], (gravity[2] if dim == 3 else 0.0)
    for i in nb.prange(n):
        fluid = ptype[i] == FLUID
        ux, uy, uz = components(vel, i)
        ax = ay = az = 0.0
        s = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            r = np.sqrt(d2)
            if r < re_n:
                s += re_n / r - 1.0
            if fluid:
                w = re_lap / r - 1.0
                vx, vy, vz = components(vel, j)
                ax += (vx - ux) * w
                ay += (vy - uy) * w
                az += (vz - uz) * w
        dens[i] = s
        if fluid:
            c = nu * lap_coef
            out[i, 0] = ux + dt * (c * ax + gx + body_accel[i, 0])
            out[i, 1] = uy + dt * (c * ay + gy + body_accel[i, 1])
            if dim == 3:
                out[i, 2] = uz + dt * (c * az + gz + body_accel[i, 2])
    return out, dens


@nb.njit(cache=True, parallel=True)
def drift(pos, vel, ptype, dt):
    """pos += dt vel in place for fluid particles (m); the others keep their positions."""
    n, dim = pos.shape
    for i in nb.prange(n):
        if ptype[i] == FLUID:
            for k in range(dim):
                pos[i, k] += dt * vel[i, k]


@nb.njit(cache=True, parallel=True)
def collision(pos, vel, ptype, ns, ni, distance, restitution, period=None):
    """Velocity after the collision model for pairs closer than `distance` (m) that approach.

    Equal-mass fluid pairs exchange (1+e)/2 of their normal approach velocity, a wall counts as
    infinite mass (the fluid particle takes all (1+e)); Jacobi-style so it is order independent
    (Koshizuka lab textbook code, collision())."""
    n, dim = pos.shape
    out = vel.copy()
    d2max = distance * distance
    for i in nb.prange(n):
        if ptype[i] != FLUID:
            continue
        ux, uy, uz = components(vel, i)
        cx = cy = cz = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= d2max or d2 == 0.0:
                continue
            r = np.sqrt(d2)
            vx, vy, vz = components(vel, j)
            vn = (ux - vx) * dx / r + (uy - vy) * dy / r + (uz - vz) * dz / r
            if vn <= 0.0:
                continue
            share = 0.5 if ptype[j] == FLUID else 1.0
            f = share * (1.0 + restitution) * vn / r
            cx -= f * dx
            cy -= f * dy
            cz -= f * dz
        out[i, 0] = ux + cx
        out[i, 1] = uy + cy
        if dim == 3:
            out[i, 2] = uz + cz
    return out


@nb.njit(cache=True, parallel=True)
def density_and_surface(pos, ptype, ns, ni, re, n0, threshold, asymmetry, period=None):
    """Number density n* (every particle) and the Dirichlet (free-surface) flags of fluid and wall particles.

    Candidate when n* < threshold * n0 (Koshizuka & Oka 1996); the candidate is kept only if its
    neighbourhood is one-sided: |sum_j w r_ij/|r_ij|| / sum_j w > asymmetry. This removes false surface
    particles inside the fluid (holes left by disorder), in the spirit of the distribution checks of
    Khayyer, Gotoh & Shao (2009) and MPS-Basic's surface_detector. Dummies are never Dirichlet."""
    n, dim = pos.shape
    dens = np.zeros(n)
    out = np.zeros(n, dtype=np.bool_)
    re2 = re * re
    for i in nb.prange(n):
        sw = 0.0
        vx = vy = vz = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            r = np.sqrt(d2)
            w = re / r - 1.0
            sw += w
            vx += w * dx / r
            vy += w * dy / r
            vz += w * dz / r
        dens[i] = sw
        if ptype[i] == DUMMY or sw >= threshold * n0:
            continue
        if sw == 0.0:
            out[i] = True
            continue
        out[i] = np.sqrt(vx * vx + vy * vy + vz * vz) / sw > asymmetry
    return dens, out


@nb.njit(cache=True, inline="always")
def add_moment(m, w, dx, dy, dz):
    """m + w r_ij r_ij^T for the symmetric moment matrix held as (m00, m01, m02, m11, m12, m22)."""
    return (m[0] + w * dx * dx, m[1] + w * dx * dy, m[2] + w * dx * dz,
            m[3] + w * dy * dy, m[4] + w * dy * dz, m[5] + w * dz * dz)


ZERO_MOMENT = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@nb.njit(cache=True, inline="always")
def solve_moment(m, ax, ay, az, dim):
    """(x, y, z, ok): C^-1 a for the symmetric moment matrix m (2x2 or 3x3); ok False when C is near singular
    (|det| < 1e-3 of the diagonal product), so the caller falls back to d/n0."""
    m00, m01, m02, m11, m12, m22 = m
    if dim == 2:
        det = m00 * m11 - m01 * m01
        scale = m00 * m11
        if scale <= 0.0 or abs(det) < 1e-3 * scale:
            return 0.0, 0.0, 0.0, False
        return (m11 * ax - m01 * ay) / det, (m00 * ay - m01 * ax) / det, 0.0, True
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    scale = m00 * m11 * m22
    if scale <= 0.0 or abs(det) < 1e-3 * scale:
        return 0.0, 0.0, 0.0, False
    c11 = m00 * m22 - m02 * m02
    c12 = m02 * m01 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    return ((c00 * ax + c01 * ay + c02 * az) / det, (c01 * ax + c11 * ay + c12 * az) / det,
            (c02 * ax + c12 * ay + c22 * az) / det, True)


@nb.njit(cache=True, inline="always")
def store_gradient(grad, i, ax, ay, az, m, corrected, dim, n0):
    """grad[i] = C_i^-1 a where corrected (and C_i invertible), else (d/n0) a."""
    gx, gy, gz, ok = solve_moment(m, ax, ay, az, dim) if corrected else (0.0, 0.0, 0.0, False)
    if not ok:
        f = dim / n0
        gx, gy, gz = f * ax, f * ay, f * az
    grad[i, 0] = gx
    grad[i, 1] = gy
    if dim == 3:
        grad[i, 2] = gz


@nb.njit(cache=True, parallel=True)
def pressure_gradient(pos, p, ptype, ns, ni, re, n0, active, corrected, period=None):
    """<grad p>_i = (d/n0) sum_j (p_j - p^_i) r_ij w_ij / |r_ij|^2 with p^_i the local minimum (Pa/m).

    Only fluid and wall particles enter (dummies carry no pressure); computed for fluid particles with
    active[i]. p^ = min over neighbours and i keeps the force repulsive (Koshizuka & Oka 1996). Where
    corrected[i], the sum is multiplied by the inverse of the moment matrix C_i = sum_j w r_ij r_ij^T/|r_ij|^2
    instead of d/n0 (gradient correction, Khayyer & Gotoh 2011 sec. 2.4), which restores the full hydrostatic
    gradient on free-surface particles whose neighbourhood is one-sided."""
    n, dim = pos.shape
    grad = np.zeros((n, dim))
    re2 = re * re
    for i in nb.prange(n):
        if ptype[i] != FLUID or not active[i]:
            continue
        # one pass: sum_j p_j e_ij w/r and sum_j e_ij w/r, then grad = (first) - p^ (second)
        pmin = p[i]
        ax = ay = az = 0.0
        sx = sy = sz = 0.0
        mom = ZERO_MOMENT
        corr = corrected[i]
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if ptype[j] == DUMMY:
                continue
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            pj = p[j]
            if pj < pmin:
                pmin = pj
            w = (re / np.sqrt(d2) - 1.0) / d2
            ax += pj * w * dx
            ay += pj * w * dy
            az += pj * w * dz
            sx += w * dx
            sy += w * dy
            sz += w * dz
            if corr:
                mom = add_moment(mom, w, dx, dy, dz)
        store_gradient(grad, i, ax - pmin * sx, ay - pmin * sy, az - pmin * sz, mom, corr, dim, n0)
    return grad


@nb.njit(cache=True, parallel=True)
def velocity_divergence(pos, vel, ptype, ns, ni, re, n0, period=None):
    """<div u>_i = (d/n0) sum_j (u_j - u_i).r_ij w_ij / |r_ij|^2 for fluid and wall particles (1/s)."""
    n, dim = pos.shape
    out = np.zeros(n)
    for i in nb.prange(n):
        if ptype[i] == DUMMY:
            continue
        s = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            r = np.sqrt(d2)
            w = weight(r, re)
            if w > 0.0:
                dot = (vel[j, 0] - vel[i, 0]) * dx + (vel[j, 1] - vel[i, 1]) * dy
                if dim == 3:
                    dot += (vel[j, 2] - vel[i, 2]) * dz
                s += dot * w / d2
        out[i] = dim / n0 * s
    return out


@nb.njit(cache=True, parallel=True)
def laplacian_scalar(pos, f, ns, ni, re, lap_coef, period=None):
    """<lap f>_i = (2d/(lambda n0)) sum_j (f_j - f_i) w_ij over all neighbours (test/diagnostic use)."""
    n, dim = pos.shape
    out = np.zeros(n)
    for i in nb.prange(n):
        s = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            d2 = dist2(pos, i, j, period)
            s += (f[j] - f[i]) * weight(np.sqrt(d2), re)
        out[i] = lap_coef * s
    return out


@nb.njit(cache=True, parallel=True)
def gradient_scalar(pos, f, ns, ni, re, n0, period=None):
    """<grad f>_i = (d/n0) sum_j (f_j - f_i) r_ij w_ij / |r_ij|^2 over all neighbours (test use)."""
    n, dim = pos.shape
    out = np.zeros((n, dim))
    for i in nb.prange(n):
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            dx, dy, dz, d2 = offset(pos, i, j, period)
            w = weight(np.sqrt(d2), re)
            if w > 0.0:
                c = (f[j] - f[i]) * w / d2
                out[i, 0] += c * dx
                out[i, 1] += c * dy
                if dim == 3:
                    out[i, 2] += c * dz
        for k in range(dim):
            out[i, k] *= dim / n0
    return out


@nb.njit(cache=True, parallel=True)
def near_surface(pos, ptype, dirichlet, ns, ni, re, period=None):
    """True for non-Dirichlet fluid/wall particles with a Dirichlet fluid neighbour closer than re."""
    n, dim = pos.shape
    out = np.zeros(n, dtype=np.bool_)
    for i in nb.prange(n):
        if ptype[i] == DUMMY or dirichlet[i]:
            continue
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if not dirichlet[j] or ptype[j] != FLUID:
                continue
            d2 = dist2(pos, i, j, period)
            if d2 < re * re:
                out[i] = True
                break
    return out


@nb.njit(cache=True, parallel=True)
def extrapolate_to_surface(pos, ptype, dirichlet, field, ns, ni, re, period=None):
    """Copy of `field` (N, dim) where each Dirichlet fluid particle takes the w-weighted mean of its
    non-Dirichlet fluid neighbours' values (kept as is when it has none, e.g. a droplet)."""
    n, dim = pos.shape
    out = field.copy()
    for i in nb.prange(n):
        if ptype[i] != FLUID or not dirichlet[i]:
            continue
        sw = 0.0
        ax = ay = az = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if ptype[j] != FLUID or dirichlet[j]:
                continue
            d2 = dist2(pos, i, j, period)
            w = weight(np.sqrt(d2), re)
            if w > 0.0:
                sw += w
                fx, fy, fz = components(field, j)
                ax += w * fx
                ay += w * fy
                az += w * fz
        if sw > 0.0:
            out[i, 0] = ax / sw
            out[i, 1] = ay / sw
            if dim == 3:
                out[i, 2] = az / sw
    return out


@nb.njit(cache=True, parallel=True)
def correct_in_place(pos, vel, ptype, grad, factor, dt):
    """vel += factor * grad, pos += dt * factor * grad for fluid particles (factor = -dt/rho)."""
    n, dim = pos.shape
    for i in nb.prange(n):
        if ptype[i] != FLUID:
            continue
        for k in range(dim):
            dv = factor * grad[i, k]
            vel[i, k] += dv
            pos[i, k] += dt * dv
