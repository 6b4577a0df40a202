"""Cell-linked-list neighbour search producing Verlet lists in CSR form (numba).

Two lists per rebuild, of radius re_max + skin and of the short operators' radius + skin; operators recompute
distances from current positions and test r < re themselves, so the lists stay valid until some particle has
moved skin/2 (kernel.timestep checks it). Deterministic: every row's columns ascending whatever the threads."""
from __future__ import annotations

import numba as nb
import numpy as np

from .weights import wrap_difference



@nb.njit(cache=True)
def _cell_coords(pos, origin, inv_cell, ncell, period):
    """Integer cell of every particle (N, 3); along a periodic axis (period[k] > 0) of the position taken modulo
    the period, so unwrapped positions bin like their images in [0, period)."""
    n, dim = pos.shape
    cc = np.zeros((n, 3), dtype=np.int64)
    for i in range(n):
        for k in range(dim):
            x = pos[i, k] - origin[k]
            if period[k] > 0.0:
                x -= period[k] * np.floor(x / period[k])
            c = int(np.floor(x * inv_cell[k]))
            if c < 0:
                c = 0
            elif c >= ncell[k]:
                c = ncell[k] - 1
            cc[i, k] = c
    return cc


@nb.njit(cache=True)
def _bin_particles(cc, ncell):
    """Counting sort of particles by linear cell index: (cell_start, sorted particle ids)."""
    n = cc.shape[0]
    total = ncell[0] * ncell[1] * ncell[2]
    lin = (cc[:, 2] * ncell[1] + cc[:, 1]) * ncell[0] + cc[:, 0]
    start = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        start[lin[i] + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[lin[i]]] = i
        fill[lin[i]] += 1
    return start, order


@nb.njit(cache=True)
def _cell_sorted(pos, order):
    """Positions in cell order (padded to 3 columns): the candidates of one cell are then contiguous in memory."""
    n, dim = pos.shape
    spos = np.zeros((n, 3))
    for q in range(n):
        i = order[q]
        for k in range(dim):
            spos[q, k] = pos[i, k]
    return spos


@nb.njit(cache=True, inline="always")
def _cell_range(c, ncell_k):
    return max(c - 1, 0), min(c + 1, ncell_k - 1)


@nb.njit(cache=True, inline="always")
def _neighbour_cell(c, off, ncell_k, periodic):
    """Cell c + off along one axis: wrapped when the axis is periodic, -1 outside a non-periodic one."""
    c += off
    if periodic:
        return c % ncell_k
    if c < 0 or c >= ncell_k:
        return -1
    return c


@nb.njit(cache=True, inline="always")
def _row_base(cc, i, oy, oz, ncell, py, pz):
    """First cell index of the row of cells (y, z offsets oy, oz from particle i's cell), -1 outside the box."""
    cz = _neighbour_cell(cc[i, 2], oz, ncell[2], pz > 0.0)
    cy = _neighbour_cell(cc[i, 1], oy, ncell[1], py > 0.0)
    if cz < 0 or cy < 0:
        return -1
    return (cz * ncell[1] + cy) * ncell[0]


@nb.njit(cache=True, inline="always")
def _pair_d2(spos, q, x, y, z, py, pz):
    """|r|^2 (m^2) from (x, y, z) to the cell-ordered candidate q, minimum image along periodic y, z."""
    dx = spos[q, 0] - x
    dy = wrap_difference(spos[q, 1] - y, py)
    dz = wrap_difference(spos[q, 2] - z, pz)
    return dx * dx + dy * dy + dz * dz


@nb.njit(cache=True, parallel=True)
def _count_pairs(spos, cc, ncell, start, order, radius2, short2, counts, short_counts, period):
    """Neighbours of every particle closer than sqrt(radius2) and sqrt(short2) (parallel over particles);
    minimum image along the periodic y and z axes of `period` (m, 0 = not periodic)."""
    n = spos.shape[0]
    py, pz = period[1], period[2]
    for q0 in nb.prange(n):
        i = order[q0]
        x, y, z = spos[q0, 0], spos[q0, 1], spos[q0, 2]
        c = 0
        cs = 0
        x0, x1 = _cell_range(cc[i, 0], ncell[0])
        for oz in range(-1, 2):
            for oy in range(-1, 2):
                base = _row_base(cc, i, oy, oz, ncell, py, pz)
                if base < 0:
                    continue
                # cells x0..x1 of one (y, z) row are consecutive: one contiguous run of candidates
                for q in range(start[base + x0], start[base + x1 + 1]):
                    d2 = _pair_d2(spos, q, x, y, z, py, pz)
                    if d2 < radius2 and q != q0:
                        c += 1
                        if d2 < short2:
                            cs += 1
        counts[i] = c
        short_counts[i] = cs


@nb.njit(cache=True)
def _fill_pairs(pos, spos, cc, ncell, start, order, radius2, short2, nbr_start, nbr_idx, short_start, short_idx,
                period):
    """Write the pairs in ascending column order without sorting: the outer loop runs over j in index order and
    appends j to the row of each neighbour i, so every row receives its columns ascending (serial by design)."""
    n, dim = pos.shape
    py, pz = period[1], period[2]
    fill = nbr_start[:-1].copy()
    sfill = short_start[:-1].copy()
    for j in range(n):
        x = pos[j, 0]
        y = pos[j, 1]
        z = pos[j, 2] if dim == 3 else 0.0
        x0, x1 = _cell_range(cc[j, 0], ncell[0])
        for oz in range(-1, 2):
            for oy in range(-1, 2):
                base = _row_base(cc, j, oy, oz, ncell, py, pz)
                if base < 0:
                    continue
                for q in range(start[base + x0], start[base + x1 + 1]):
                    d2 = _pair_d2(spos, q, x, y, z, py, pz)
                    if d2 < radius2:
                        i = order[q]
                        if i == j:
                            continue
                        nbr_idx[fill[i]] = j
                        fill[i] += 1
                        if d2 < short2:
                            short_idx[sfill[i]] = j
                            sfill[i] += 1


def build_lists(pos: np.ndarray, radius: float, short_radius: float, period=None):
    """Two CSR Verlet lists at once: (start, idx) of all pairs closer than `radius` and of those closer than
    `short_radius` (m), excluding i itself, every row's columns ascending (sums then run in a thread-independent
    order and the PPE's CSR rows are sorted).

    Cell-linked list with cells of edge `radius`, candidates read from a cell-ordered copy of the positions, so
    the 3 cells of a row of cells are one contiguous run. Before (2026-12-16): per-particle rows filled in
    parallel, then sorted, then the short list filtered out of the long one.

    period: (dim,) m per axis, 0 = not periodic (None = no axis): pairs by the minimum image along the y and z
    axes whose period is > 0, for unwrapped positions (kernel.weights.offset gives the operators the same image).
    A periodic axis needs period >= 3 radius (three distinct cells, one image per pair); x cannot be periodic
    (its cells are the contiguous runs)."""
    n, dim = pos.shape
    if n == 0:
        empty = (np.zeros(1, np.int64), np.zeros(0, np.int64))
        return empty + empty
    per = np.zeros(3)
    if period is not None:
        per[:dim] = np.asarray(period, dtype=np.float64)
        check_period(per[:dim], radius)
    lo = pos.min(axis=0) - 1e-9
    hi = pos.max(axis=0) + 1e-9
    ncell = np.ones(3, dtype=np.int64)
    ncell[:dim] = np.maximum(1, np.ceil((hi - lo) / radius).astype(np.int64))
    origin = np.zeros(3)
    origin[:dim] = lo
    inv_cell = np.full(3, 1.0 / radius)
    for k in range(dim):
        if per[k] > 0.0:
            ncell[k] = int(np.floor(per[k] / radius))
            origin[k] = 0.0
            inv_cell[k] = ncell[k] / per[k]
    cc = _cell_coords(pos, origin, inv_cell, ncell, per)
    start, order = _bin_particles(cc, ncell)
    spos = _cell_sorted(pos, order)
    short2 = min(short_radius, radius) ** 2
    counts = np.zeros(n, dtype=np.int64)
    short_counts = np.zeros(n, dtype=np.int64)
    _count_pairs(spos, cc, ncell, start, order, radius * radius, short2, counts, short_counts, per)
    nbr_start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=nbr_start[1:])
    short_start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(short_counts, out=short_start[1:])
    nbr_idx = np.empty(nbr_start[-1], dtype=np.int64)
    short_idx = np.empty(short_start[-1], dtype=np.int64)
    _fill_pairs(pos, spos, cc, ncell, start, order, radius * radius, short2, nbr_start, nbr_idx, short_start,
                short_idx, per)
    return nbr_start, nbr_idx, short_start, short_idx


def check_period(period, radius: float) -> None:
    """ValueError unless every periodic axis (period > 0, m) is y or z and at least 3 list radii (m) long."""
    period = np.asarray(period, dtype=np.float64)
    if period[0] > 0.0:
        raise ValueError("period along x: only the y and z axes can be periodic (kernel.neighbours)")
    short = [(k, float(L)) for k, L in enumerate(period) if 0.0 < L < 3.0 * radius]
    if short:
        k, L = short[0]
        raise ValueError(f"period along axis {k} = {L:.4g} m: at least 3 neighbour-list radii = {3 * radius:.4g} m")


def build_neighbour_list(pos: np.ndarray, radius: float, period=None) -> tuple[np.ndarray, np.ndarray]:
    """CSR Verlet list (start[N+1], idx) of all pairs closer than `radius` (m), excluding i itself; period as
    build_lists."""
    ns, ni, _, _ = build_lists(pos, radius, 0.0, period)
    return ns, ni


@nb.njit(cache=True)
def max_displacement(pos: np.ndarray, ref: np.ndarray) -> float:
    """Largest particle displacement (m) since the list was built at positions `ref`."""
    n, dim = pos.shape
    best = 0.0
    for i in range(n):
        d2 = 0.0
        for k in range(dim):
            t = pos[i, k] - ref[i, k]
            d2 += t * t
        if d2 > best:
            best = d2
    return np.sqrt(best)
