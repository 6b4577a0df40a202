"""Implicit (backward Euler) viscous step of MPS with a per-particle viscosity from a rheology (numba).

For every fluid particle i the predicted velocity u* solves

    u*_i − Δt <∇·(ν ∇u*)>_i = ũ_i,    ũ = u^k + Δt (g + a_body),

with the MPS Laplacian of Koshizuka & Oka (Nucl. Sci. Eng. 123 (1996) 421) and a pair viscosity,

    <∇·(ν ∇u)>_i = (2d/(λ n0)) Σ_j ν_ij (u_j − u_i) w_ij,   ν_ij = 2 ν_i ν_j/(ν_i + ν_j),

over every neighbour closer than re_lap. To second order the pair sum is ∇·(ν∇u) (the (∇u)ᵀ∇ν part of
∇·(2νD) is not modelled; it vanishes at constant ν and in unidirectional shear). The harmonic mean is the
mean of resistances in series and is symmetric in (i, j), so the matrix
A = I − Δt L_ν over the fluid unknowns is symmetric; its off-diagonals are −Δt c ν_ij w_ij ≤ 0 and its diagonal
1 + Δt c Σ_j ν_ij w_ij exceeds their row sum by 1: a symmetric, strictly diagonally dominant M-matrix, hence SPD,
for any Δt (backward Euler is unconditionally stable: no viscous Δt limit, unlike the explicit
Δt ≤ 0.2 l0²/ν). Wall and dummy neighbours are Dirichlet data: they enter with their prescribed velocity on the
right-hand side (no slip, moving walls) and with the fluid particle's own viscosity (ν_ij = ν_i). The same
idea for particle methods: Takahashi et al., "Implicit formulation for SPH-based viscous fluids", Comput.
Graph. Forum 34(2) (2015) (SPD system, CG, variable viscosity); Weiler et al., Comput. Graph. Forum 37(2)
(2018). Derivation, tests and measurements in docs/viscosity.md.

Variable viscosity is Picard-lagged: ν_i = ν(γ̇(u^k)) from the start-of-step velocity u^k, so the system is
linear (one lag per step; a steady state is a fixed point of the Picard iteration of the nonlinear problem).
The previous step's pressure force enters the predictor and leaves it again (`implicit_viscous_step`), so a
fluid at rest in hydrostatic balance is not dragged by the no-slip walls.

Solve. The unknown is the viscous increment δ = u* − ũ: A δ = r0 with r0 = Δt L_ν ũ (the explicit viscous
update at ũ). CG stops when ||r0 − A δ||₂ ≤ tolerance ||r0||₂, so a small viscous correction to a large
velocity is resolved to the same relative accuracy as a large one. One matrix and one preconditioner
(IC(0), symmetric Gauss–Seidel or Jacobi, from kernel.preconditioners) serve the d velocity components."""
from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .particles import FLUID
from .pressure_poisson import PoissonSystem
from .rheology import RheologyParams
from .shear_rate import no_period, periodic_offset, shear_rate
from .solvers import _dot, factor_preconditioner, pcg_iterate

VISCOUS_PRECONDITIONERS = {"ic0": 1, "sgs": 2, "jacobi": 0}
"""Preconditioner name -> code of preconditioners._precondition (config fluid.viscous_preconditioner)."""


@dataclass(frozen=True)
class ImplicitViscosity:
    """Settings of the implicit viscous step: the rheology and the CG stopping rule."""

    rheology: RheologyParams = field(default_factory=RheologyParams)
    tolerance: float = 1e-6
    """Relative residual of the viscous increment (see the module docstring)."""
    max_iterations: int = 1000
    """CG iteration cap per velocity component."""
    preconditioner: str = "ic0"


@dataclass(frozen=True)
class ViscousSolveInfo:
    """CG iterations summed over the components, whether every component converged, the worst residual."""

    iterations: int
    converged: bool
    residual: float


@nb.njit(cache=True)
def fluid_ids(ptype):
    """Row of every particle in the viscous system (-1 for non-fluid) and the fluid particle ids in row order."""
    n = ptype.shape[0]
    uid = np.full(n, -1, dtype=np.int64)
    m = 0
    for i in range(n):
        if ptype[i] == FLUID:
            uid[i] = m
            m += 1
    rows = np.empty(m, dtype=np.int64)
    for i in range(n):
        if uid[i] >= 0:
            rows[uid[i]] = i
    return uid, rows


@nb.njit(cache=True, inline="always")
def pair_viscosity(nu_i, nu_j):
    """Harmonic mean 2 ν_i ν_j/(ν_i + ν_j) (m²/s), 0 when both are 0."""
    s = nu_i + nu_j
    return 2.0 * nu_i * nu_j / s if s > 0.0 else 0.0


@nb.njit(cache=True, parallel=True)
def _row_counts(pos, uid, rows, ns, ni, re, period):
    m = rows.shape[0]
    counts = np.zeros(m, dtype=np.int64)
    re2 = re * re
    for r in nb.prange(m):
        i = rows[r]
        c = 1
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if uid[j] < 0:
                continue
            d2 = periodic_offset(pos, i, j, period)[3]
            if 0.0 < d2 < re2:
                c += 1
        counts[r] = c
    return counts


@nb.njit(cache=True, parallel=True)
def _fill(pos, vel, uid, rows, ns, ni, re, coef, nu, period, indptr, indices, data, diag, r0):
    """Rows of A = I − coef L_ν (coef = Δt 2d/(λ n0)) and r0 = coef L_ν vel at vel (Dirichlet data included),
    for every column of vel (the dim velocity components, plus the swirl of a 2.5D section: at most 3 columns).

    Columns come out sorted (neighbour rows are sorted by particle id and rows number the fluid in id order),
    as the IC(0) factorisation needs; the diagonal is put in its sorted place."""
    m = rows.shape[0]
    ncomp = vel.shape[1]
    re2 = re * re
    for r in nb.prange(m):
        i = rows[r]
        out = indptr[r]
        diag_slot = -1
        dsum = 0.0
        bx = by = bz = 0.0
        ux, uy = vel[i, 0], vel[i, 1]
        uz = vel[i, 2] if ncomp == 3 else 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            d2 = periodic_offset(pos, i, j, period)[3]
            if d2 >= re2 or d2 == 0.0:
                continue
            w = re / np.sqrt(d2) - 1.0
            cj = uid[j]
            a = coef * w * (pair_viscosity(nu[i], nu[j]) if cj >= 0 else nu[i])
            dsum += a
            bx += a * (vel[j, 0] - ux)
            by += a * (vel[j, 1] - uy)
            if ncomp == 3:
                bz += a * (vel[j, 2] - uz)
            if cj < 0:
                continue
            if diag_slot < 0 and cj > r:
                diag_slot = out
                indices[out] = r
                out += 1
            indices[out] = cj
            data[out] = -a
            out += 1
        if diag_slot < 0:
            diag_slot = out
            indices[out] = r
        d = 1.0 + dsum
        data[diag_slot] = d
        diag[r] = d
        r0[r, 0] = bx
        r0[r, 1] = by
        if ncomp == 3:
            r0[r, 2] = bz


def assemble_viscous(pos, vel, ptype, ns, ni, re, coef, nu, period=None):
    """(A, r0): A = I − coef L_ν over the fluid particles as a PoissonSystem (SPD CSR, `unknowns` = fluid ids)
    and r0 (m, ncomp) = coef L_ν vel, the explicit viscous update of every column of `vel` (N, ncomp ≤ 3; m/s),
    whose non-fluid rows are the walls' and dummies' prescribed values. coef = Δt 2d/(λ n0) of radius re (s/m²);
    nu: ν per particle (m²/s, only fluid entries are read); period as in `kernel.shear_rate`."""
    period = no_period(pos.shape[1]) if period is None else np.ascontiguousarray(period, dtype=np.float64)
    nu = np.ascontiguousarray(nu, dtype=np.float64)
    uid, rows = fluid_ids(ptype)
    m = rows.shape[0]
    counts = _row_counts(pos, uid, rows, ns, ni, re, period)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    nnz = int(indptr[-1])
    indices = np.empty(nnz, dtype=np.int32)
    data = np.empty(nnz, dtype=np.float64)
    diag = np.empty(m, dtype=np.float64)
    r0 = np.zeros((m, vel.shape[1]))
    _fill(pos, vel, uid, rows, ns, ni, re, coef, nu, period, indptr, indices, data, diag, r0)
    system = PoissonSystem(indptr, indices, data, diag, rows, np.ones(m, dtype=np.bool_))
    return system, r0


@nb.njit(cache=True)
def _pcg_columns(indptr, indices, data, diag, B, tol, maxiter, kind):
    """Solve A X[:, k] = B[:, k] for every column k by PCG from X = 0 (solvers.pcg_iterate), factorising the
    preconditioner once; stops a column when ||B_k - A X_k|| <= tol ||B_k||. Returns (X, iterations summed,
    all converged, worst residual)."""
    m, ncol = B.shape
    X = np.zeros((m, ncol))
    agg = np.zeros(0, dtype=np.int64)
    f, coarse = factor_preconditioner(indptr, indices, data, kind, agg)
    total = 0
    ok_all = True
    worst = 0.0
    for k in range(ncol):
        r = B[:, k].copy()
        bnorm = np.sqrt(_dot(r, r))
        if bnorm == 0.0:
            continue
        x = np.zeros(m)
        it, converged, rel = pcg_iterate(indptr, indices, data, diag, x, r, bnorm, tol, maxiter, kind, f, coarse,
                                         agg)
        X[:, k] = x
        total += it
        ok_all = ok_all and converged
        worst = max(worst, rel)
    return X, total, ok_all, worst


def solve_viscous(system: PoissonSystem, r0: np.ndarray, tolerance: float, max_iterations: int,
                  preconditioner: str = "ic0") -> tuple[np.ndarray, ViscousSolveInfo]:
    """The increments δ (m, dim) of A δ = r0, one PCG per velocity component sharing A and its preconditioner."""
    kind = VISCOUS_PRECONDITIONERS[preconditioner]
    if system.size == 0:
        return np.zeros_like(r0), ViscousSolveInfo(0, True, 0.0)
    x, it, ok, res = _pcg_columns(system.indptr, system.indices, system.data, system.diag,
                                  np.ascontiguousarray(r0), tolerance, max_iterations, kind)
    return x, ViscousSolveInfo(int(it), bool(ok), float(res))


def particle_viscosity(pos, vel, ptype, ns, ni, re_grad, n0_grad, rheology: RheologyParams,
                       period=None) -> np.ndarray:
    """ν_i (m²/s) of every particle from the rheology at the shear rate of `vel` (the Picard lag: pass u^k);
    a constant array for the Newtonian model (no shear rate computed). A third column of `vel` in 2D is a 2.5D
    section's swirl w, whose shear the rate of strain includes (kernel.shear_rate: γ̇² + |∇w|²)."""
    if not rheology.model.uses_shear_rate:
        return np.full(pos.shape[0], rheology.nu)
    return rheology.kinematic_viscosity(shear_rate(pos, vel, ptype, ns, ni, re_grad, n0_grad, period))


def implicit_viscous_step(pos, vel, vel_tilde, ptype, ns, ni, re_lap, lap_coef, re_grad, n0_grad, dt,
                          model: ImplicitViscosity, period=None,
                          pressure_accel=None) -> tuple[np.ndarray, ViscousSolveInfo]:
    """u* (N, dim, m/s) of (I − Δt L_ν) u* = ũ for the fluid particles; the other rows are vel_tilde's.
    vel and vel_tilde may carry one more column than dim, a 2.5D section's swirl (the circumferential velocity,
    m/s; kernel.timestep): it is diffused with the same matrix, its shear enters the viscosity, no pressure acts
    on it.

    vel: u^k, the start-of-step velocity the viscosity is taken from (Picard lag); vel_tilde: ũ = u^k +
    Δt (g + a_body) on fluid rows and the walls' and dummies' prescribed velocities (the Dirichlet data) on the
    others. Positions r^k with the Laplacian radius re_lap (m) and lap_coef = 2d/(λ n0) (1/m²); the shear rate
    with the gradient radius re_grad and its n0. period: see `kernel.shear_rate` (None = not periodic).

    pressure_accel (N, dim; m/s², optional): the previous step's pressure acceleration −∇p^k/ρ. It is added to
    ũ for the solve and taken off again after it (the incremental pressure-correction predictor of Van Kan,
    SIAM J. Sci. Stat. Comput. 7 (1986) 870): u* = ũ + δ, (I − Δt L_ν)(ũ + Δt a_p + δ) = ũ + Δt a_p. The
    viscous step then acts on the velocity the fluid has with all of last step's forces, so a fluid at rest in
    hydrostatic balance (g = ∇p/ρ) gets δ = 0 and the uniform u* = Δt g the pressure projection removes
    exactly; without it the no-slip walls would diffuse the gravity increment Δt g, which is no gradient, and
    leave a wall-bound error the projection cannot cancel (docs/viscosity.md)."""
    nu = particle_viscosity(pos, vel, ptype, ns, ni, re_grad, n0_grad, model.rheology, period)
    target = vel_tilde
    if pressure_accel is not None:
        target = np.array(vel_tilde, dtype=np.float64, copy=True)
        target[ptype == FLUID, :pressure_accel.shape[1]] += dt * pressure_accel[ptype == FLUID]
    system, r0 = assemble_viscous(pos, target, ptype, ns, ni, re_lap, dt * lap_coef, nu, period)
    delta, info = solve_viscous(system, r0, model.tolerance, model.max_iterations, model.preconditioner)
    out = np.array(vel_tilde, dtype=np.float64, copy=True)
    out[system.unknowns] += delta
    return out, info


@nb.njit(cache=True, parallel=True)
def viscous_acceleration(pos, vel, ptype, ns, ni, re, lap_coef, nu, period):
    """Explicit <∇·(ν∇u)>_i = (2d/(λ n0)) Σ_j ν_ij (u_j − u_i) w_ij for fluid particles (m/s², 0 elsewhere), the
    same pair form and Dirichlet treatment as the implicit matrix (A u = u − Δt this, wall terms included).
    At constant ν and no period it is the viscous part of operators.viscosity_gravity."""
    n, dim = pos.shape
    out = np.zeros((n, dim))
    re2 = re * re
    for i in nb.prange(n):
        if ptype[i] != FLUID:
            continue
        ax = ay = az = 0.0
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            d2 = periodic_offset(pos, i, j, period)[3]
            if d2 >= re2 or d2 == 0.0:
                continue
            w = re / np.sqrt(d2) - 1.0
            a = w * (pair_viscosity(nu[i], nu[j]) if ptype[j] == FLUID else nu[i])
            ax += a * (vel[j, 0] - vel[i, 0])
            ay += a * (vel[j, 1] - vel[i, 1])
            if dim == 3:
                az += a * (vel[j, 2] - vel[i, 2])
        out[i, 0] = lap_coef * ax
        out[i, 1] = lap_coef * ay
        if dim == 3:
            out[i, 2] = lap_coef * az
    return out
