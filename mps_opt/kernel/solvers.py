"""Linear solvers for the PPE, in a registry: numba PCG (Jacobi or IC(0) preconditioner, warm start) and
scipy paths used to cross-check it.

Convergence criterion for every solver: ||b - A x||_2 <= tolerance * ||b||_2 (relative to the right-hand
side, so it does not depend on the warm start). Dot products are summed serially in index order, so the
result is bit-identical for any thread count."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numba as nb
import numpy as np

from .pressure_poisson import PoissonSystem


@dataclass(frozen=True)
class SolveResult:
    """Solution, iterations taken, whether the tolerance was met and the final relative residual."""

    x: np.ndarray
    iterations: int
    converged: bool
    residual: float


@nb.njit(cache=True, parallel=True)
def _spmv(indptr, indices, data, x, out):
    m = indptr.shape[0] - 1
    for r in nb.prange(m):
        s = 0.0
        for q in range(indptr[r], indptr[r + 1]):
            s += data[q] * x[indices[q]]
        out[r] = s


@nb.njit(cache=True)
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@nb.njit(cache=True)
def strict_triangle(indptr, indices, data, upper):
    """Strictly lower (upper = False) or upper part of a CSR matrix with sorted columns, as CSR with int32
    columns, plus its diagonal: (ptr, idx, val, diag). The starting point of the IC(0)/RIC(0) factors."""
    m = indptr.shape[0] - 1
    ptr = np.zeros(m + 1, dtype=np.int64)
    for r in range(m):
        c = 0
        for q in range(indptr[r], indptr[r + 1]):
            if (indices[q] > r) if upper else (indices[q] < r):
                c += 1
        ptr[r + 1] = ptr[r] + c
    idx = np.empty(ptr[m], dtype=np.int32)
    val = np.empty(ptr[m], dtype=np.float64)
    diag = np.empty(m, dtype=np.float64)
    for r in range(m):
        p = ptr[r]
        for q in range(indptr[r], indptr[r + 1]):
            col = indices[q]
            if (col > r) if upper else (col < r):
                idx[p] = col
                val[p] = data[q]
                p += 1
            elif col == r:
                diag[r] = data[q]
    return ptr, idx, val, diag


@nb.njit(cache=True)
def ic0_factor(indptr, indices, data):
    """Incomplete Cholesky IC(0), A ~ L L^T on A's own pattern, of a CSR matrix with sorted columns.

    Returns (lptr, lidx, lval, dinv): the strictly lower part of L by rows (CSR, int32 columns) and
    1/diag(L). Left-looking by rows, with row r's columns marked in a dense array. A row whose pivot would
    not be positive keeps A's diagonal (cannot happen for the diagonally dominant PPE M-matrix). Measured
    (2D, d/h 0.015, 4870 rows): a branch-free sentinel variant was 20 % slower, and storing L^T for a
    gathering backward solve cost more to build (0.4 ms) than it saved in 20 solves."""
    m = indptr.shape[0] - 1
    lptr, lidx, lval, adiag = strict_triangle(indptr, indices, data, False)
    dinv = np.empty(m, dtype=np.float64)
    where = np.full(m, -1, dtype=np.int64)
    for r in range(m):
        start, end = lptr[r], lptr[r + 1]
        for q in range(start, end):
            where[lidx[q]] = q
        d = adiag[r]
        for q in range(start, end):
            c = lidx[q]
            s = lval[q]
            # L[r,c] = (A[r,c] - sum_k L[r,k] L[c,k]) / L[c,c]; every k of row c is < c, so a k that row r
            # also holds sits before q and is already final
            for t in range(lptr[c], lptr[c + 1]):
                pk = where[lidx[t]]
                if pk >= 0:
                    s -= lval[pk] * lval[t]
            s *= dinv[c]
            lval[q] = s
            d -= s * s
        if d <= 0.0:
            d = adiag[r]
        dinv[r] = 1.0 / np.sqrt(d)
        for q in range(start, end):
            where[lidx[q]] = -1
    return lptr, lidx, lval, dinv


@nb.njit(cache=True)
def _ic0_apply(f, r, z, tmp):
    """z = (L L^T)^-1 r by forward then backward substitution; f = ic0_factor(...)."""
    lptr, lidx, lval, dinv = f
    m = lptr.shape[0] - 1
    for i in range(m):
        s = r[i]
        for q in range(lptr[i], lptr[i + 1]):
            s -= lval[q] * tmp[lidx[q]]
        tmp[i] = s * dinv[i]
    for i in range(m - 1, -1, -1):
        zi = tmp[i] * dinv[i]
        z[i] = zi
        for q in range(lptr[i], lptr[i + 1]):
            tmp[lidx[q]] -= lval[q] * zi


RIC_RELAXATION = 0.97
"""Weight of the dropped fill moved to the diagonal in pcg_ric0 (0 = IC(0), 1 = MIC(0)). Measured on captured 2D
still-water systems at tolerance 1e-6 (d/h 0.015 / 0.005): 0.9 → 21 / 38 iterations, 0.95 → 19 / 23–34,
0.97 → 18 / 22–32, 0.99 → 19 / 31, 1.0 → 24–25 / 47, against IC(0)'s 27–28 / 51–52. Fewer iterations to the
same residual do not mean the same answer: at 1e-6 standard MPS's probe std reads 1.90 ± 0.37 % (IC(0): 2.31;
converged: 2.39), and RIC(0) needs 1e-7 (docs/kernel.md)."""


@nb.njit(cache=True)
def ric0_factor(indptr, indices, data, omega):
    """Relaxed modified incomplete Cholesky RIC(0) on A's own pattern, right-looking: A ~ U^T U.

    Fill that IC(0) drops is moved, times omega, to the diagonals of both rows it couples, so for omega = 1 the
    factor keeps A's row sums (MIC, Gustafsson 1978), which lowers the condition number from O(h^-2) to O(h^-1)
    on Poisson problems; omega < 1 (Axelsson & Lindskog 1986) guards the pivots. omega = 0 is IC(0) exactly.
    Returns (uptr, uidx, uval, dinv): the strictly upper part of U by rows (= L = U^T by columns), int32 columns,
    and 1/diag(U). A pivot that would not be positive keeps A's diagonal."""
    m = indptr.shape[0] - 1
    uptr, uidx, uval, adiag = strict_triangle(indptr, indices, data, True)
    diag = adiag.copy()
    dinv = np.empty(m, dtype=np.float64)
    for k in range(m):
        d = diag[k]
        if d <= 0.0:
            d = adiag[k]
        dinv[k] = 1.0 / np.sqrt(d)
        start, end = uptr[k], uptr[k + 1]
        for q in range(start, end):
            uval[q] *= dinv[k]
        # Schur update of the rows below k by the outer product of row k of U
        for a in range(start, end):
            i = uidx[a]
            li = uval[a]
            diag[i] -= li * li
            # merge the sorted columns j > i of row k with the sorted row i (both ascending)
            t, tend = uptr[i], uptr[i + 1]
            for b in range(a + 1, end):
                j = uidx[b]
                upd = li * uval[b]
                while t < tend and uidx[t] < j:
                    t += 1
                if t < tend and uidx[t] == j:
                    uval[t] -= upd
                else:
                    diag[i] -= omega * upd
                    diag[j] -= omega * upd
    return uptr, uidx, uval, dinv


@nb.njit(cache=True)
def _ric0_apply(f, r, z, tmp):
    """z = (U^T U)^-1 r: forward substitution by columns of U^T (scatter), backward by rows of U (gather)."""
    uptr, uidx, uval, dinv = f
    m = uptr.shape[0] - 1
    for i in range(m):
        tmp[i] = r[i]
    for k in range(m):
        yk = tmp[k] * dinv[k]
        tmp[k] = yk
        for q in range(uptr[k], uptr[k + 1]):
            tmp[uidx[q]] -= uval[q] * yk
    for k in range(m - 1, -1, -1):
        s = tmp[k]
        for q in range(uptr[k], uptr[k + 1]):
            s -= uval[q] * z[uidx[q]]
        z[k] = s * dinv[k]


@nb.njit(cache=True)
def _sgs_apply(indptr, indices, data, diag, r, z, tmp):
    """z = M^-1 r for the symmetric Gauss-Seidel preconditioner M = (D + L) D^-1 (D + L^T); uses A itself,
    so unlike IC(0) it costs no factorisation (the PPE matrix changes every step)."""
    m = indptr.shape[0] - 1
    for i in range(m):
        s = r[i]
        for q in range(indptr[i], indptr[i + 1]):
            c = indices[q]
            if c < i:
                s -= data[q] * tmp[c]
        tmp[i] = s / diag[i]
    for i in range(m):
        tmp[i] *= diag[i]
    for i in range(m - 1, -1, -1):
        s = tmp[i]
        for q in range(indptr[i], indptr[i + 1]):
            c = indices[q]
            if c > i:
                s -= data[q] * z[c]
        z[i] = s / diag[i]


@nb.njit(cache=True)
def coarse_factor(indptr, indices, data, agg):
    """Dense Cholesky factor (lower) of the Galerkin coarse matrix P^T A P, P = piecewise-constant
    aggregation; P^T A P is SPD when A is and every aggregate is non-empty."""
    m = indptr.shape[0] - 1
    nc = 0
    for r in range(m):
        nc = max(nc, agg[r] + 1)
    L = np.zeros((nc, nc))
    for r in range(m):
        ar = agg[r]
        for q in range(indptr[r], indptr[r + 1]):
            L[ar, agg[indices[q]]] += data[q]
    for j in range(nc):
        s = L[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if s <= 0.0:
            s = abs(L[j, j]) + 1e-300
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, nc):
            t = L[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return L


@nb.njit(cache=True)
def _coarse_add(L, agg, r, z):
    """z += P (L L^T)^-1 P^T r (additive coarse-grid correction)."""
    nc = L.shape[0]
    rc = np.zeros(nc)
    for i in range(r.shape[0]):
        rc[agg[i]] += r[i]
    for i in range(nc):
        s = rc[i]
        for k in range(i):
            s -= L[i, k] * rc[k]
        rc[i] = s / L[i, i]
    for i in range(nc - 1, -1, -1):
        s = rc[i]
        for k in range(i + 1, nc):
            s -= L[k, i] * rc[k]
        rc[i] = s / L[i, i]
    for i in range(r.shape[0]):
        z[i] += rc[agg[i]]


@nb.njit(cache=True)
def _precondition(kind, indptr, indices, data, diag, f, r, z, tmp, coarse, agg):
    if kind == 3:
        _ic0_apply(f, r, z, tmp)
        _coarse_add(coarse, agg, r, z)
    elif kind == 4:
        _ric0_apply(f, r, z, tmp)
    elif kind == 1:
        _ic0_apply(f, r, z, tmp)
    elif kind == 2:
        _sgs_apply(indptr, indices, data, diag, r, z, tmp)
    else:
        for i in range(r.shape[0]):
            z[i] = r[i] / diag[i]


@nb.njit(cache=True)
def _pcg(indptr, indices, data, diag, b, x0, tol, maxiter, kind, agg):
    m = b.shape[0]
    x = x0.copy()
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        return np.zeros(m), 0, True, 0.0
    r = np.empty(m)
    _spmv(indptr, indices, data, x, r)
    for i in range(m):
        r[i] = b[i] - r[i]
    rnorm = np.sqrt(_dot(r, r))
    if rnorm <= tol * bnorm:
        return x, 0, True, rnorm / bnorm
    coarse = np.zeros((1, 1))
    if kind == 3:
        coarse = coarse_factor(indptr, indices, data, agg)
    if kind == 1 or kind == 3:
        f = ic0_factor(indptr, indices, data)
    elif kind == 4:
        f = ric0_factor(indptr, indices, data, RIC_RELAXATION)
    else:
        f = ic0_factor(indptr[:1], indices[:0], data[:0])  # empty factor, same type
    tmp = np.empty(m)
    z = np.empty(m)
    _precondition(kind, indptr, indices, data, diag, f, r, z, tmp, coarse, agg)
    pdir = z.copy()
    rz = _dot(r, z)
    ap = np.empty(m)
    it = 0
    while it < maxiter:
        it += 1
        _spmv(indptr, indices, data, pdir, ap)
        alpha = rz / _dot(pdir, ap)
        rr = 0.0
        for i in range(m):  # update and ||r||^2 in one serial pass (index order: thread-independent)
            x[i] += alpha * pdir[i]
            r[i] -= alpha * ap[i]
            rr += r[i] * r[i]
        rnorm = np.sqrt(rr)
        if rnorm <= tol * bnorm:
            return x, it, True, rnorm / bnorm
        _precondition(kind, indptr, indices, data, diag, f, r, z, tmp, coarse, agg)
        rz_new = _dot(r, z)
        beta = rz_new / rz
        rz = rz_new
        for i in range(m):
            pdir[i] = z[i] + beta * pdir[i]
    return x, it, False, rnorm / bnorm


_NO_AGG = np.zeros(0, dtype=np.int64)
Solver = Callable[[PoissonSystem, np.ndarray, np.ndarray, float, int], SolveResult]
SOLVERS: dict[str, Solver] = {}
"""Registry name -> solve(system, b, x0, tolerance, max_iterations)."""


def register_solver(name: str):
    """Decorator adding a PPE solver to SOLVERS under `name`."""

    def deco(fn: Solver) -> Solver:
        SOLVERS[name] = fn
        return fn

    return deco


PRECONDITIONERS = {
    "pcg_jacobi": (0, "Numba CG preconditioned with the diagonal (Jacobi), warm-started from x0."),
    "pcg_ic0": (1, "Numba CG preconditioned with incomplete Cholesky IC(0), warm-started from x0."),
    "pcg_sgs": (2, "Numba CG preconditioned with symmetric Gauss-Seidel (no set-up cost), warm-started from x0."),
    "pcg_ric0": (4, "Numba CG preconditioned with relaxed modified incomplete Cholesky RIC(0) (omega = "
                    f"{RIC_RELAXATION}), warm-started from x0: fewer iterations than IC(0), slower factorisation."),
    "pcg_ic0_2l": (3, "Numba CG with IC(0) plus an additive Galerkin coarse correction on spatial aggregates "
                      "(P^T A P factorised densely each solve); plain IC(0) when the system has no aggregates."),
}
"""Numba PCG variants: registry name -> (preconditioner code of _precondition, description)."""


def _numba_pcg(name: str, kind: int, doc: str) -> Solver:
    def solve(system, b, x0, tolerance, max_iterations):
        k, agg = kind, _NO_AGG
        if kind == 3:
            if system.aggregates is None:
                k = 1
            else:
                agg = system.aggregates
        x, it, ok, res = _pcg(system.indptr, system.indices, system.data, system.diag, b, x0, tolerance,
                              max_iterations, k, agg)
        return SolveResult(x, int(it), bool(ok), float(res))

    solve.__name__ = f"solve_{name}"
    solve.__doc__ = doc
    return register_solver(name)(solve)


for _name, (_kind, _doc) in PRECONDITIONERS.items():
    _numba_pcg(_name, _kind, _doc)

USES_AGGREGATES = frozenset(name for name, (kind, _) in PRECONDITIONERS.items() if kind == 3)
"""Solvers whose PoissonSystem must carry spatial aggregates (assembly builds them only for these)."""


@register_solver("scipy_direct")
def solve_scipy_direct(system, b, x0, tolerance, max_iterations):
    """Sparse LU from scipy (SuperLU): the reference the iterative solvers are checked against."""
    import scipy.sparse.linalg as spla

    if system.size == 0:
        return SolveResult(np.zeros(0), 0, True, 0.0)
    x = spla.spsolve(system.to_scipy().tocsc(), b)
    bn = np.linalg.norm(b)
    res = float(np.linalg.norm(b - system.to_scipy() @ x) / bn) if bn > 0 else 0.0
    return SolveResult(np.asarray(x), 1, True, res)


@register_solver("scipy_cg")
def solve_scipy_cg(system, b, x0, tolerance, max_iterations):
    """scipy.sparse.linalg.cg with a Jacobi preconditioner (same stopping rule, relative to ||b||)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    if system.size == 0:
        return SolveResult(np.zeros(0), 0, True, 0.0)
    count = [0]

    def cb(_):
        count[0] += 1

    m_inv = sp.diags(1.0 / system.diag)
    x, info = spla.cg(system.to_scipy(), b, x0=x0, rtol=tolerance, atol=0.0, maxiter=max_iterations, M=m_inv,
                      callback=cb)
    bn = np.linalg.norm(b)
    res = float(np.linalg.norm(b - system.to_scipy() @ x) / bn) if bn > 0 else 0.0
    return SolveResult(x, count[0], info == 0, res)
