"""Khayyer–Gotoh higher-order MPS stabilisers: HS and ECS source terms, CMPS gradient (numba).

References (formulas re-derived here; the equations as used are written out in each docstring):

* [KG09] A. Khayyer, H. Gotoh, "Modified moving particle semi-implicit methods for the prediction of 2D wave
  impact pressure", Coastal Eng. 56 (2009) 419–440: higher-order source (HS), i.e. the PPE source from the
  analytic time derivative of the number density, Dn_i/Dt = Σ_j w'(r_ij) (r_ij·u_ij)/r_ij.
* [KG08] A. Khayyer, H. Gotoh, "Development of CMPS method for accurate water-surface tracking in breaking
  waves", Coastal Eng. J. 50 (2008) 179–207: CMPS, the antisymmetric (momentum-conserving) pressure
  gradient with bracket (p_i + p_j) − (p̂_i + p̂_j). (Coastal Eng. 55:236 (2008) is the companion CISPH paper
  of Khayyer, Gotoh & Shao, which uses the same antisymmetric idea for ISPH.)
* [KG11] A. Khayyer, H. Gotoh, "Enhancement of stability and accuracy of the moving particle semi-implicit
  method", J. Comput. Phys. 230 (2011) 3093–3118: error-compensating source (ECS) and the moment-matrix
  gradient correction (GC).

The source-term forms were cross-checked against the open-source OpenMPS code (HS: −re Σ r·u/|r|³; ECS:
|ε| Dn/Dt + |Dn/Dt| ε inside the same ρ/(n0 Δt) factor as HS), not against the papers' typeset equations,
which were not available while this was written.

Conventions are those of `operators.py`: CSR neighbour lists (ns, ni) without i itself, each operator applies
its own radius re (m) and skips coincident pairs, sums run in list order (thread-count independent), and
source terms are b of A p = b with A = −lap/ρ (b in 1/s²; b > 0 raises the pressure).

Renormalisation. On the perfect square/cubic lattice, Σ_j (re/|r_j|³) r_j r_jᵀ = (S/d) I with
S = Σ_j re/|r_j| (`lattice_sum_re_over_r`), so (d/S) Σ_j re/|r_ij|³ (r_ij·u_ij) is exactly div u for a linear
velocity field. The papers' HS divides by n0 instead of S/d and so reads S/(d n0) times the divergence
(1.4175 in 2D at re = 2.1 l0, the kernel's projection gain, `weights.lattice_constants`)."""
from __future__ import annotations

from functools import lru_cache

import numba as nb
import numpy as np

from .operators import ZERO_MOMENT, add_moment, store_gradient
from .particles import DUMMY, FLUID
from .weights import components, dist2, lattice_offsets, offset


@nb.njit(cache=True, inline="always")
def _rate_sum(pos, vel, ns, ni, i, re, period=None):
    """Σ_j re/|r_ij|³ (r_ij·u_ij) over every neighbour closer than re (1/s); equals −Dn_i/Dt."""
    re2 = re * re
    s = 0.0
    ux, uy, uz = components(vel, i)
    for q in range(ns[i], ns[i + 1]):
        j = ni[q]
        dx, dy, dz, d2 = offset(pos, i, j, period)
        if d2 >= re2 or d2 == 0.0:
            continue
        vx, vy, vz = components(vel, j)
        s += re * (dx * (vx - ux) + dy * (vy - uy) + dz * (vz - uz)) / (d2 * np.sqrt(d2))
    return s


@nb.njit(cache=True, parallel=True)
def density_rate(pos, vel, ptype, ns, ni, re, period=None):
    """Analytic number-density rate Dn_i/Dt = Σ_j w'(|r_ij|) (r_ij·u_ij)/|r_ij| = −Σ_j re/|r_ij|³ (r_ij·u_ij)
    for every particle (1/s) [KG09].

    w = re/r − 1, so w' = −re/r²; r_ij = r_j − r_i, u_ij = u_j − u_i. Every neighbour type enters (fluid,
    wall, dummy) with its own, possibly prescribed, velocity: this is the exact time derivative of
    `operators.number_density` for particles moving with `vel` (away from pairs at exactly r = re, where w'
    jumps). `ptype` is unused; it keeps the operator signatures uniform."""
    n = pos.shape[0]
    out = np.zeros(n)
    for i in nb.prange(n):
        out[i] = -_rate_sum(pos, vel, ns, ni, i, re, period)
    return out


@lru_cache(maxsize=64)
def lattice_sum_re_over_r(re_over_l0: float, dim: int) -> float:
    """S = Σ_j re/|r_j| over the perfect square (2D) / cubic (3D) lattice of spacing 1 within re (dimensionless).

    Scale-free (re/r does not change with l0). Since re/r = w + 1, S = n0 + N (N neighbours), and
    S = projection_gain · d · n0 of `weights.lattice_constants`."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    offs = lattice_offsets(int(np.ceil(re_over_l0)) + 1, dim)
    r = np.sqrt((offs**2).sum(axis=1))
    r = r[r < re_over_l0]
    return float((re_over_l0 / r).sum())


@nb.njit(cache=True, parallel=True)
def hs_divergence(pos, vel, ptype, ns, ni, re, s_lattice, period=None):
    """Renormalised higher-order (HS) divergence <div u>_i = (d/S) Σ_j re/|r_ij|³ (r_ij·u_ij) = −(d/S) Dn_i/Dt
    (1/s), for fluid and wall particles; 0 for dummies (as `operators.velocity_divergence`).

    s_lattice = S = `lattice_sum_re_over_r(re/l0, d)`. With it the operator is exact for u = A r + u0 on the
    perfect lattice (div = tr A). [KG09]'s source uses (1/n0) Σ_j ... instead, which is S/(d n0) times this
    (1.4175 in 2D at re = 2.1 l0, 1.2377 at 3.1). Every neighbour type enters, like the number density."""
    n, dim = pos.shape
    out = np.zeros(n)
    coef = dim / s_lattice
    for i in nb.prange(n):
        if ptype[i] == DUMMY:
            continue
        out[i] = coef * _rate_sum(pos, vel, ns, ni, i, re, period)
    return out


@nb.njit(cache=True, parallel=True)
def local_min_pressure(pos, p, ptype, ns, ni, re, period=None):
    """p̂_i = min(p_i, p_j over non-dummy neighbours j closer than re) for every particle (Pa).

    The same minimum as `operators.pressure_gradient` takes (Koshizuka & Oka 1996); dummies carry no
    pressure and never enter."""
    n = pos.shape[0]
    re2 = re * re
    out = np.empty(n)
    for i in nb.prange(n):
        m = p[i]
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if ptype[j] == DUMMY:
                continue
            d2 = dist2(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            m = min(m, p[j])
        out[i] = m
    return out


@nb.njit(cache=True, parallel=True)
def symmetric_pressure_gradient(pos, p, p_floor, ptype, ns, ni, re, n0, active, corrected, period=None):
    """<grad p>_i = (d/n0) Σ_j [(p_i + p_j) − (f_i + f_j)] r_ij w_ij/|r_ij|² (Pa/m) with a per-particle floor f.

    The bracket is symmetric in (i, j) and r_ij antisymmetric, so with d/n0 every pair exerts equal and
    opposite forces (linear momentum conserved exactly over a closed set of equal-mass particles) [KG08].
    f = `local_min_pressure` is CMPS (`cmps_pressure_gradient`); f = 0 is the plain symmetric form, which is
    exact for linear p on the perfect lattice (Σ_j r_ij w/r² = 0 there). Fluid and wall particles enter,
    dummies do not; computed for fluid particles with active[i]. Where corrected[i], d/n0 is replaced by the
    inverse moment matrix C_i⁻¹, C_i = Σ_j w r_ij r_ijᵀ/|r_ij|² (GC, [KG11]), falling back to d/n0 when C_i is
    near singular; GC breaks the pairwise antisymmetry."""
    n, dim = pos.shape
    grad = np.zeros((n, dim))
    re2 = re * re
    for i in nb.prange(n):
        if ptype[i] != FLUID or not active[i]:
            continue
        ax = ay = az = 0.0
        mom = ZERO_MOMENT
        corr = corrected[i]
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if ptype[j] == DUMMY:
                continue
            dx, dy, dz, d2 = offset(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            w = (re / np.sqrt(d2) - 1.0) / d2
            bracket = (p[i] + p[j]) - (p_floor[i] + p_floor[j])
            ax += bracket * w * dx
            ay += bracket * w * dy
            az += bracket * w * dz
            if corr:
                mom = add_moment(mom, w, dx, dy, dz)
        store_gradient(grad, i, ax, ay, az, mom, corr, dim, n0)
    return grad


def cmps_pressure_gradient(pos, p, ptype, ns, ni, re, n0, active, corrected, period=None):
    """CMPS pressure gradient [KG08] (Pa/m), same signature and return as `operators.pressure_gradient`:

        <grad p>_i = (d/n0) Σ_j [(p_i + p_j) − (p̂_i + p̂_j)] r_ij w_ij/|r_ij|²,

    p̂ = `local_min_pressure` computed for every particle first. Each pair's bracket is ≥ 0 (p ≥ p̂), so every
    pair force is repulsive, and with d/n0 the pair forces are equal and opposite (momentum conserving).
    Where corrected[i] the GC matrix replaces d/n0 ([KG11]; see `symmetric_pressure_gradient`).

    Caution (derived and tested, tests/test_higher_order.py): for a linear field p = p0 + g·r on the perfect
    lattice p̂ = p − c with one constant c wherever the neighbourhoods are full, so the bracket is the constant
    2c and the gradient is exactly 0, corrected or not: the p̂_j term subtracts the gradient of p̂, which
    equals that of p. The force in a uniform pressure gradient then comes only from the disorder of the
    particle distribution (Σ_j r_ij w/r² ≠ 0), unlike `operators.pressure_gradient`, which is exact there.
    Plain Python: two numba passes (p̂ first, then the gradient)."""
    p_hat = local_min_pressure(pos, p, ptype, ns, ni, re, period)
    return symmetric_pressure_gradient(pos, p, p_hat, ptype, ns, ni, re, n0, active, corrected, period)


def zero_floor_pressure_gradient(pos, p, ptype, ns, ni, re, n0, active, corrected, period=None):
    """The antisymmetric pair form with the floor at the global minimum pressure 0 (Pa/m), same signature as
    `operators.pressure_gradient`: exact for linear p on the lattice, momentum conserving (kernel.pressure_gradient
    = cmps)."""
    return symmetric_pressure_gradient(pos, p, np.zeros_like(p), ptype, ns, ni, re, n0, active, corrected, period)


def hs_source(div_star, dt):
    """HS source b = −<div u*>/Δt (1/s²) of A p = b [KG09], with div_star the `hs_divergence` of the predicted
    velocity u* at the predicted positions r*.

    The HS PPE is <lap p> = −(ρ/(n0 Δt)) Dn*/Dt = (ρ/(n0 Δt)) Σ_j re/|r_ij|³ (r_ij·u*_ij), i.e. the projection
    lap p = (ρ/Δt) div u* with (1/n0) Dn/Dt = −div u. In our b = −<lap p>/ρ that is (1/(n0 Δt)) Dn*/Dt; with
    the renormalised (1/n0) Dn/Dt → −div (no lattice factor S/(d n0)) it is −div*/Δt: a compressing u*
    (div < 0) gives b > 0 and raises the pressure."""
    return -np.asarray(div_star, dtype=np.float64) / dt


def ecs_term(div_k, n_k, n0, dt):
    """The error-compensating part of `ecs_source` alone (1/s²): (|ε| ṙ + |ṙ| ε)/Δt² with ε = (n^k − n0)/n0
    and ṙ = −Δt <div u>^k (the per-step density change at time k, renormalised). Equal to 2 ε |ṙ|/Δt² when
    the error is growing (sign ε = sign ṙ) and exactly 0 when it is already shrinking."""
    eps = (np.asarray(n_k, dtype=np.float64) - n0) / n0
    rate = -dt * np.asarray(div_k, dtype=np.float64)
    return (np.abs(eps) * rate + np.abs(rate) * eps) / dt**2


def ecs_source(div_star, div_k, n_k, n0, dt):
    """HS + ECS source [KG11] (1/s²):

        b = −div*/Δt + |ε| (−div^k)/Δt + |Δt div^k| ε/Δt²,   ε = (n^k − n0)/n0,

    div* = `hs_divergence` of u* at r*, div^k = `hs_divergence` of u^k at r^k and n^k the number density at
    r^k (time k, the previous corrected state). [KG11]'s ECS added to HS is
    |(n^k−n0)/n0| (ρ/(n0 Δt)) (Dn/Dt)^k + |(Δt/n0)(Dn/Dt)^k| (ρ/Δt²) (n^k−n0)/n0; with the renormalised
    (1/n0) Dn/Dt → −div and b = (that)/ρ it is the expression above.

    Signs (why +, checked against the compensating logic, not only transcribed): b > 0 raises the pressure
    (the standard source (n* − n0)/(n0 Δt²) is positive when compressed). A compressed state ε > 0 must raise
    the pressure: its term |Δt div^k| ε/Δt² has the sign of ε, with a coefficient |Δt div^k| ≥ 0 that
    vanishes when the density is not changing. A compressing rate −div^k > 0 must raise the pressure: its term
    |ε| (−div^k)/Δt has the sign of −div^k, with a coefficient |ε| that vanishes at zero error. b is therefore
    non-decreasing in ε and in −div^k (∂b/∂ε ∝ sign(ε) ṙ + |ṙ| ≥ 0, ∂b/∂ṙ ∝ |ε| + ε sign(ṙ) ≥ 0), and the two
    terms cancel when the error is already shrinking (ε > 0 while expanding, ε < 0 while compressing): ECS
    acts only against a growing density error (see `ecs_term`). With ε = 0 and div^k = 0 it is `hs_source`.
    ε is the raw number-density error (not renormalised), as in [KG11]; near a free surface n^k < n0 by
    kernel truncation, so ε is meaningful only for inner particles."""
    return hs_source(div_star, dt) + ecs_term(div_k, n_k, n0, dt)
