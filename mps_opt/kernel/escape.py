"""Fluid particles that leave the container are taken out of the flow instead of ending the run.

Public particle codes do the same: MPS-Basic turns such a particle into a ghost that no operator sees, and
DualSPHysics excludes particles that leave its domain and goes on. Here the particle becomes type LOST, at rest,
with p = 0, parked on a lattice of spacing > the Verlet-list radius outside the box, so it has no neighbours
(every operator skips it) and no two parked particles meet.

The container is the walls' horizontal extent, open upwards (gravity, along -z, brings back what rises), down to
the scene box's floor margin. A particle that crosses the walls' outer face above the walls' top has *spilled*
over them (physics: water leaving an open tank); one that crosses it lower, or falls below the floor margin, has
gone through a wall and is *lost* (a numerical leak). Both count as volume loss; the run calls itself diverged
only when the lost share exceeds run.max_lost_fraction."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .particles import FLUID, LOST

PARK_ROW = 8
"""Parked particles per row of the parking lattice (keeps its extent, hence the cell grid, small)."""


@dataclass(frozen=True)
class Container:
    """Where fluid may be (m): lo/hi per axis (hi = +inf upwards), the walls' top, and the parking lattice."""

    lo: np.ndarray
    hi: np.ndarray
    wall_top: float
    park: np.ndarray
    spacing: float

    @classmethod
    def of_scene(cls, pos: np.ndarray, ptype: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray,
                 list_radius: float, period=()) -> "Container":
        """From the initial walls (any non-fluid particle) and the scene box; without walls, the box itself.
        Unbounded along the periodic axes of `period` (m per axis, 0 = not periodic): fluid runs round them."""
        walls = ptype != FLUID
        lo, hi = np.array(box_lo, dtype=np.float64), np.array(box_hi, dtype=np.float64)
        wall_top = float(hi[-1])
        if walls.any():
            lo[:-1] = pos[walls, :-1].min(axis=0)
            hi[:-1] = pos[walls, :-1].max(axis=0)
            wall_top = float(pos[walls, -1].max())
        spacing = 1.5 * list_radius
        park = np.append(hi[:-1] + spacing, lo[-1] - spacing)  # beside the container, below its floor margin
        hi[-1] = np.inf
        for k, length in enumerate(period):
            if length > 0.0:
                lo[k], hi[k] = -np.inf, np.inf
        return cls(lo=lo, hi=hi, wall_top=wall_top, park=park, spacing=spacing)


def park_escaped(pos, vel, p, ptype, box: Container, n_parked: int):
    """(pos, vel, p, ptype, spilled, lost): the fluid particles outside the container turned LOST and parked.

    n_parked: particles parked before (their slots are taken). spilled / lost: how many of them left over the
    walls' top / through a wall or the floor (module docstring). Returns new arrays (the inputs are not changed);
    the inputs themselves when nothing left."""
    out = (ptype == FLUID) & np.any((pos < box.lo) | (pos > box.hi), axis=1)
    idx = np.nonzero(out)[0]
    if idx.size == 0:
        return pos, vel, p, ptype, 0, 0
    over = pos[idx, -1] >= box.wall_top
    pos, vel, p, ptype = pos.copy(), vel.copy(), p.copy(), ptype.copy()
    slot = n_parked + np.arange(idx.size)
    if pos.shape[1] == 2:
        offset = np.stack([slot % PARK_ROW, -(slot // PARK_ROW)], axis=1)
    else:
        offset = np.stack([slot % PARK_ROW, (slot // PARK_ROW) % PARK_ROW, -(slot // PARK_ROW**2)], axis=1)
    pos[idx] = box.park + box.spacing * offset
    vel[idx] = 0.0
    p[idx] = 0.0
    ptype[idx] = LOST
    spilled = int(over.sum())
    return pos, vel, p, ptype, spilled, int(idx.size) - spilled
