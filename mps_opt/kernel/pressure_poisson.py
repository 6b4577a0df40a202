"""Assembly of the MPS pressure Poisson equation as a symmetric positive definite CSR matrix.

Unknowns are the fluid and wall particles that are not Dirichlet (free-surface) particles; dummies only
count in the number density. Row i of A p = b reads (Koshizuka & Oka 1996, with the sign flipped so that A
is SPD):  c sum_j w_ij (p_i - p_j) + a_i p_i = b_i, c = 2d/(lambda n0 rho), over fluid and wall neighbours
within re_lap; Dirichlet neighbours (p = 0) add only to the diagonal. a_i holds the optional
compressibility term alpha/dt^2. A connected cluster of unknowns with no Dirichlet neighbour would make A
singular; its diagonal is raised by the factor (1 + boost)."""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from .particles import DUMMY
from .weights import dist2


@dataclass(frozen=True)
class PoissonSystem:
    """CSR matrix (indptr, indices, data) over `unknowns` (particle ids); diag is A's diagonal."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    diag: np.ndarray
    unknowns: np.ndarray
    anchored: np.ndarray
    aggregates: np.ndarray | None = None
    """Coarse aggregate (0..nc-1) of every unknown, for two-level preconditioners; None if not built."""

    @property
    def size(self) -> int:
        return self.unknowns.shape[0]

    def to_scipy(self):
        """The same matrix as scipy.sparse.csr_matrix (for cross-checks and the scipy solver path)."""
        import scipy.sparse as sp

        return sp.csr_matrix((self.data, self.indices, self.indptr), shape=(self.size, self.size))


@nb.njit(cache=True)
def unknown_ids(ptype, dirichlet):
    """Row index per particle (-1 for dummies and Dirichlet particles) and the list of unknowns."""
    n = ptype.shape[0]
    uid = np.full(n, -1, dtype=np.int64)
    m = 0
    for i in range(n):
        if ptype[i] != DUMMY and not dirichlet[i]:
            uid[i] = m
            m += 1
    unknowns = np.empty(m, dtype=np.int64)
    for i in range(n):
        if uid[i] >= 0:
            unknowns[uid[i]] = i
    return uid, unknowns


@nb.njit(cache=True, parallel=True)
def _row_counts(pos, ptype, uid, unknowns, ns, ni, re, period=None):
    m = unknowns.shape[0]
    counts = np.zeros(m, dtype=np.int64)
    re2 = re * re
    for r in nb.prange(m):
        i = unknowns[r]
        c = 1
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if uid[j] < 0:
                continue
            d2 = dist2(pos, i, j, period)
            if 0.0 < d2 < re2:
                c += 1
        counts[r] = c
    return counts


@nb.njit(cache=True, parallel=True)
def _fill(pos, ptype, uid, unknowns, ns, ni, re, coef, diag_extra, indptr, indices, data, diag, anchor, period=None):
    m = unknowns.shape[0]
    re2 = re * re
    for r in nb.prange(m):
        i = unknowns[r]
        pos_out = indptr[r]
        dsum = 0.0
        has_dirichlet = False
        diag_slot = -1
        for q in range(ns[i], ns[i + 1]):
            j = ni[q]
            if ptype[j] == DUMMY:
                continue
            d2 = dist2(pos, i, j, period)
            if d2 >= re2 or d2 == 0.0:
                continue
            w = re / np.sqrt(d2) - 1.0
            dsum += w
            if uid[j] < 0:
                has_dirichlet = True
                continue
            if diag_slot < 0 and uid[j] > r:
                diag_slot = pos_out
                indices[pos_out] = r
                pos_out += 1
            indices[pos_out] = uid[j]
            data[pos_out] = -coef * w
            pos_out += 1
        if diag_slot < 0:
            diag_slot = pos_out
            indices[pos_out] = r
        d = coef * dsum + diag_extra[r]
        data[diag_slot] = d
        diag[r] = d
        anchor[r] = has_dirichlet


@nb.njit(cache=True)
def _anchored_clusters(indptr, indices, seed_anchor):
    """Propagate `anchored` through the matrix graph (BFS from rows next to a Dirichlet particle)."""
    m = indptr.shape[0] - 1
    anchored = seed_anchor.copy()
    stack = np.empty(m, dtype=np.int64)
    top = 0
    for r in range(m):
        if anchored[r]:
            stack[top] = r
            top += 1
    while top > 0:
        top -= 1
        r = stack[top]
        for q in range(indptr[r], indptr[r + 1]):
            c = indices[q]
            if not anchored[c]:
                anchored[c] = True
                stack[top] = c
                top += 1
    return anchored


@nb.njit(cache=True)
def _boost_unanchored(indptr, indices, data, diag, anchored, boost):
    m = indptr.shape[0] - 1
    for r in range(m):
        if anchored[r]:
            continue
        for q in range(indptr[r], indptr[r + 1]):
            if indices[q] == r:
                data[q] *= 1.0 + boost
        diag[r] *= 1.0 + boost


@nb.njit(cache=True)
def spatial_aggregates(pos, unknowns, size, max_count=0):
    """Aggregate id per unknown: the square/cubic cell of edge `size` (m) it falls in, numbered 0..nc-1.

    max_count > 0 enlarges the edge until the bounding box holds at most that many cells, so the dense coarse
    factorisation (nc^3/3 flops per step) stays bounded as the resolution grows."""
    m = unknowns.shape[0]
    dim = pos.shape[1]
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    for r in range(m):
        for k in range(dim):
            v = pos[unknowns[r], k]
            lo[k] = min(lo[k], v)
            hi[k] = max(hi[k], v)
    if max_count > 0:
        while True:
            cells = 1
            for k in range(dim):
                cells *= int((hi[k] - lo[k]) / size) + 1
            if cells <= max_count:
                break
            size *= 1.1
    ncell = np.ones(3, dtype=np.int64)
    for k in range(dim):
        ncell[k] = int((hi[k] - lo[k]) / size) + 1
    cell_of = np.empty(m, dtype=np.int64)
    for r in range(m):
        c = 0
        for k in range(dim - 1, -1, -1):
            c = c * ncell[k] + int((pos[unknowns[r], k] - lo[k]) / size)
        cell_of[r] = c
    label = np.full(ncell[0] * ncell[1] * ncell[2], -1, dtype=np.int64)
    agg = np.empty(m, dtype=np.int64)
    nc = 0
    for r in range(m):
        c = cell_of[r]
        if label[c] < 0:
            label[c] = nc
            nc += 1
        agg[r] = label[c]
    return agg


def assemble_pressure_poisson(pos, ptype, dirichlet, ns, ni, re_lap, coef, diag_extra, boost,
                              aggregate_size: float = 0.0, max_aggregates: int = 0, period=None) -> PoissonSystem:
    """Build A (SPD) of the PPE; diag_extra is a scalar or per-particle array added to the diagonal;
    aggregate_size > 0 (m) also groups the unknowns into spatial aggregates for the two-level solver, at most
    max_aggregates of them when that is > 0; period: the minimum image of kernel.weights.offset (None = none)."""
    uid, unknowns = unknown_ids(ptype, dirichlet)
    m = unknowns.shape[0]
    extra = np.broadcast_to(np.asarray(diag_extra, dtype=np.float64), (ptype.shape[0],))[unknowns].copy()
    # two passes (count, then fill): measured faster than one pass into padded rows plus a compaction
    # (1.2 against 1.6 ms per step at d/h 0.015; probably page faults on its large buffers, allocated every step)
    counts = _row_counts(pos, ptype, uid, unknowns, ns, ni, re_lap, period)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    nnz = int(indptr[-1])
    indices = np.empty(nnz, dtype=np.int32)  # half the index traffic of int64 in every CG iteration
    data = np.empty(nnz, dtype=np.float64)
    diag = np.empty(m, dtype=np.float64)
    seed = np.zeros(m, dtype=np.bool_)
    _fill(pos, ptype, uid, unknowns, ns, ni, re_lap, coef, extra, indptr, indices, data, diag, seed, period)
    anchored = _anchored_clusters(indptr, indices, seed | (extra > 0.0))
    if not anchored.all():
        _boost_unanchored(indptr, indices, data, diag, anchored, boost)
    aggregates = spatial_aggregates(pos, unknowns, aggregate_size, max_aggregates) if aggregate_size > 0.0 and m > 0 else None
    return PoissonSystem(indptr, indices, data, diag, unknowns, anchored, aggregates)
