"""Wall, dummy and fluid particles from signed-distance solids, all on one Cartesian lattice of spacing l0.

Every particle sits on the lattice origin + k l0 (default origin l0/2 on every axis: the cell centres that
scenes/geometry.py uses), so each lattice point is decided once, by the sign of the solid's distance: it is
solid or it is not. Joints of unions can then neither double a particle nor leave a hole, walls on lattice
planes are exact, and a fluid particle next to any wall, flat, curved or jointed, sees the full lattice within
its radius: n = n0 (tests/test_geometry_walls.py). The price is a staircase surface on curved walls (particles
within half a spacing of the true surface are on one side or the other); a surface-following wall lattice
would trade that for number-density errors and is not done here.

Layers by signed distance d (m): wall  -n_wall l0 < d <= 0, dummy  -(n_wall + n_dummy) l0 < d <= -n_wall l0,
fluid  d > 0 and d >= gap (default 0), inside the fluid region. Points with |d| < 1e-9 l0 count as on the
surface (solid)."""
from __future__ import annotations

import math

import numpy as np

from ..kernel.particles import DUMMY, FLUID, WALL

SNAP = 1e-9
"""Distances within SNAP l0 of zero count as zero: a lattice point on a lattice-aligned surface is solid
whatever the rounding of its coordinates."""


def _bounds(bounds, dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float arrays of one dimension with lo < hi, or a ValueError saying what was wrong."""
    try:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds = {bounds!r}: must be (lo, hi), two points of 2 or 3 coordinates (m)") from None
    if lo.shape != hi.shape or lo.shape[0] not in (2, 3) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"bounds = {bounds!r}: must be (lo, hi), two points of 2 or 3 finite coordinates (m)")
    if dim is not None and lo.shape[0] != dim:
        raise ValueError(f"bounds = {bounds!r}: {lo.shape[0]}D bounds for a {dim}D solid")
    if np.any(hi <= lo):
        raise ValueError(f"bounds = {bounds!r}: need lo < hi on every axis")
    return lo, hi


def _check_l0(l0: float) -> float:
    if not (isinstance(l0, (int, float)) and math.isfinite(l0) and l0 > 0.0):
        raise ValueError(f"l0 = {l0!r}: particle spacing must be in (0, inf) m")
    return float(l0)


def lattice_points(l0: float, bounds, origin=None) -> np.ndarray:
    """Every lattice point origin + k l0 inside the closed box bounds = (lo, hi), as an (N, dim) array (m).

    origin defaults to l0/2 on every axis (cell centres of the scenes' tanks); C order, last axis fastest."""
    l0 = _check_l0(l0)
    lo, hi = _bounds(bounds)
    dim = lo.shape[0]
    o = np.full(dim, 0.5 * l0) if origin is None else np.asarray(origin, dtype=np.float64).reshape(-1)
    if o.shape[0] != dim or not np.all(np.isfinite(o)):
        raise ValueError(f"origin = {origin!r}: must be {dim} finite coordinates (m)")
    eps = 1e-9
    k_lo = np.ceil((lo - o) / l0 - eps).astype(np.int64)
    k_hi = np.floor((hi - o) / l0 + eps).astype(np.int64)
    axes = [o[a] + np.arange(k_lo[a], k_hi[a] + 1) * l0 for a in range(dim)]
    if any(ax.size == 0 for ax in axes):
        return np.zeros((0, dim))
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)


def dummy_layers_for(re_max: float) -> int:
    """Dummy layers (behind the wall layers) that give every wall particle, and so every fluid particle, the full
    lattice within re_max (in units of l0): ceil(re_max). The distance is 1-Lipschitz, so a neighbour of a wall
    particle (d > -n_wall l0) closer than re_max l0 has d > -(n_wall + re_max) l0, which these layers cover."""
    if not (isinstance(re_max, (int, float)) and math.isfinite(re_max) and re_max > 0.0):
        raise ValueError(f"re_max = {re_max!r}: largest kernel radius / l0 must be in (0, inf)")
    return int(math.ceil(re_max - 1e-9))


def _layers(n_wall_layers: int, n_dummy_layers: int | None, re_max: float | None) -> tuple[int, int]:
    if not (isinstance(n_wall_layers, (int, np.integer)) and n_wall_layers >= 1):
        raise ValueError(f"n_wall_layers = {n_wall_layers!r}: must be an integer >= 1")
    if n_dummy_layers is None:
        if re_max is None:
            raise ValueError("wall_particles: give n_dummy_layers or re_max (largest kernel radius / l0)")
        return int(n_wall_layers), dummy_layers_for(re_max)
    if re_max is not None:
        raise ValueError(f"n_dummy_layers = {n_dummy_layers!r} and re_max = {re_max!r}: give one, not both")
    if not (isinstance(n_dummy_layers, (int, np.integer)) and n_dummy_layers >= 0):
        raise ValueError(f"n_dummy_layers = {n_dummy_layers!r}: must be an integer >= 0")
    return int(n_wall_layers), int(n_dummy_layers)


def classify(d: np.ndarray, l0: float, n_wall_layers: int, n_dummy_layers: int) -> np.ndarray:
    """Type code per signed distance d (m): WALL, DUMMY, or -1 (not a wall particle: outside the solid or deeper
    than the last dummy layer)."""
    d = np.where(np.abs(d) < SNAP * l0, 0.0, d)
    out = np.full(d.shape, -1, dtype=np.int8)
    out[(d <= 0.0) & (d > -n_wall_layers * l0)] = WALL
    out[(d <= -n_wall_layers * l0) & (d > -(n_wall_layers + n_dummy_layers) * l0)] = DUMMY
    return out


def _sdf(solid, pts: np.ndarray) -> np.ndarray:
    if solid.dim != pts.shape[1]:
        raise ValueError(f"a {solid.dim}D solid on {pts.shape[1]}D bounds")
    return np.asarray(solid.distance(pts), dtype=np.float64)


def wall_particles(solid, l0: float, bounds, *, re_max: float | None = None, n_dummy_layers: int | None = None,
                   n_wall_layers: int = 1, origin=None) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, dim) m, types int8 WALL / DUMMY) of the solid's lattice points within bounds: n_wall_layers
    wall layers below its surface, then n_dummy_layers dummy layers, or dummy_layers_for(re_max) of them
    (re_max = the largest kernel radius / l0, e.g. 3.1 -> 4 layers). bounds must hold the solid near the fluid.
    Every surface of the solid inside bounds gets its layers: wall a fluid space with its Complement (~space),
    not with a finite shell, whose outside face would get a wall layer too."""
    l0 = _check_l0(l0)
    n_wall, n_dummy = _layers(n_wall_layers, n_dummy_layers, re_max)
    pts = lattice_points(l0, _bounds(bounds, solid.dim), origin)
    ptype = classify(_sdf(solid, pts), l0, n_wall, n_dummy)
    keep = ptype >= 0
    return pts[keep], ptype[keep]


def _fluid_mask(d_solid: np.ndarray | None, d_region: np.ndarray | None, l0: float, gap: float) -> np.ndarray:
    if not (isinstance(gap, (int, float)) and math.isfinite(gap) and gap >= 0.0):
        raise ValueError(f"gap = {gap!r}: clearance from the solid must be in [0, inf) m")
    n = (d_solid if d_solid is not None else d_region).shape[0]
    mask = np.ones(n, dtype=bool)
    if d_solid is not None:
        d = np.where(np.abs(d_solid) < SNAP * l0, 0.0, d_solid)
        mask &= (d > 0.0) & (d >= gap - SNAP * l0)
    if d_region is not None:
        mask &= d_region < 0.0
    return mask


def fluid_particles(l0: float, bounds, *, solid=None, region=None, gap: float = 0.0, origin=None) -> np.ndarray:
    """Fluid lattice points (N, dim) m within bounds: inside `region` (distance < 0; everywhere when None) and
    outside `solid` by at least `gap` (distance > 0 and >= gap, m; no solid when None).

    gap = 0 is the default and leaves no hole: on the shared lattice every particle is at least l0 from every
    other, so nothing needs clearing. A gap > 0 empties the lattice points within it next to curved walls
    (measured inside a 2D cylinder of radius 5.3 l0 at re = 2.1 l0: gap l0/4 leaves fluid particles with n
    16.8 % below n0, gap l0/2 33.6 %; tests/test_geometry_walls.py); on lattice-aligned flat walls, whose
    first fluid layer is l0/2 out, gap <= l0/2 changes nothing."""
    l0 = _check_l0(l0)
    if solid is None and region is None:
        raise ValueError("fluid_particles: give a solid, a region, or both")
    dim = (solid or region).dim
    pts = lattice_points(l0, _bounds(bounds, dim), origin)
    d_solid = _sdf(solid, pts) if solid is not None else None
    d_region = _sdf(region, pts) if region is not None else None
    return pts[_fluid_mask(d_solid, d_region, l0, gap)]


def scene_particles(solid, l0: float, bounds, *, region=None, gap: float = 0.0, re_max: float | None = None,
                    n_dummy_layers: int | None = None, n_wall_layers: int = 1,
                    origin=None) -> tuple[np.ndarray, np.ndarray]:
    """Fluid, wall and dummy particles in one pass over the lattice (the solid's distance evaluated once per
    point): (positions (N, dim) m, types int8 FLUID / WALL / DUMMY), fluid first, then walls and dummies in
    lattice order. Arguments as in wall_particles and fluid_particles."""
    l0 = _check_l0(l0)
    n_wall, n_dummy = _layers(n_wall_layers, n_dummy_layers, re_max)
    pts = lattice_points(l0, _bounds(bounds, solid.dim), origin)
    d = _sdf(solid, pts)
    walls = classify(d, l0, n_wall, n_dummy)
    fluid = _fluid_mask(d, _sdf(region, pts) if region is not None else None, l0, gap)
    solid_pts = walls >= 0
    pos = np.concatenate([pts[fluid], pts[solid_pts]])
    ptype = np.concatenate([np.full(int(fluid.sum()), FLUID, dtype=np.int8), walls[solid_pts]])
    return pos, ptype
