"""The seal gap's 3D check (`seal_gap` with scene.dim = 3): the 2D meridional section extruded into a slab that is
periodic along the circumference, with the roller's surfaces sliding along it at the rim speed (docs/seal.md).

The gap is a thin annulus (w / R = 0.04 at the default design), so a short arc of it, unrolled, is a slab: x along the
roller axis (as in the section), y along the circumference (periodic, `slab_layers` l0 long), z up. The roller's wall
particles (every wall and dummy particle below the path's floor on the cavity side of the bath wall: the gap's floor, a
stepped path's risers, the roller's end face under the gap, the cavity's floor; roller_mask) keep their positions and slide at U = omega R_gap along y
(kernel.motion.SlidingSurface), so the mud in the gap is sheared by the swirl as in the machine; the collar, the bath's
walls and the cavity's far wall stand. What the slab keeps that the section drops: the swirl and its shear (which yields
a Bingham mud across the whole thin gap at any speed: its stress is uniform there). What it still drops: the annulus'
curvature and so the centrifugal force of the swirl (3 % of the head at the default design, docs/seal.md), the rest of
the circumference (the slab is the lowest point's section, the worst), and any flow longer than the slab along the
circumference.

Metrics are the section's: the same zones measured on the particles' (x, z) positions with each particle's 3D
number-density volume divided by the slab depth (m^2 per metre of circumference), so every number reads as the 2D
section's; plus `swirl_ratio`, the gap mud's mean circumferential speed over U (plane Couette: 0.5)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kernel.motion import SlidingSurface
from ..kernel.particles import FLUID
from .fluid_volume import number_density_all, particle_volumes

SPIN_UP = 0.05
"""s: the roller's cosine ramp from rest to omega (the mud starts at rest)."""


def min_layers(list_radius_l0: float) -> int:
    """Smallest periodic slab (in l0) the kernel's cell list accepts: 3 list radii (kernel.neighbours)."""
    return int(math.ceil(3.0 * list_radius_l0 - 1e-9))


def roller_mask(pos2: np.ndarray, ptype: np.ndarray, layout) -> np.ndarray:
    """Wall and dummy particles of the turning roller in the section (x, y up): below the path's floor
    (layout.floor: y < 0 for a plain gap or grooves, the staircase of a stepped path) on the cavity side of the
    bath's wall (x > 0). The collar, above the path, and the bath's walls stand."""
    return (ptype != FLUID) & (pos2[:, 1] < layout.floor(pos2[:, 0])) & (pos2[:, 0] > 0.0)


def extrude(pos2: np.ndarray, layers: int, l0: float) -> np.ndarray:
    """Section positions (x, y up; m) to slab positions (x, circumference, up): `layers` copies at y = (k + 1/2) l0."""
    n = pos2.shape[0]
    out = np.empty((n * layers, 3))
    for k in range(layers):
        out[k * n:(k + 1) * n, 0] = pos2[:, 0]
        out[k * n:(k + 1) * n, 1] = (k + 0.5) * l0
        out[k * n:(k + 1) * n, 2] = pos2[:, 1]
    return out


@dataclass
class GapSwirlSampler:
    """A section sampler plus `swirl_ratio`, the gap mud's mean circumferential speed over U (plane Couette: 0.5),
    averaged over the section's measuring window; subclasses say where the swirl comes from (`record_swirl`)."""

    inner: object
    rim_speed: float
    layout: object
    """The design (scenes.seal_geometry.SealLayout): the gap's path is 0 <= x <= L, floor(x) .. floor(x) + w across."""
    window_start: float
    """s: start of the measuring window (the section sampler's)."""

    def __post_init__(self):
        self.swirl: list[float] = []

    def __getattr__(self, name):  # rows, zone_rows, profiles of the section's sampler
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def record_swirl(self, pos, fluid, swirl, across: int) -> None:
        """Append the mean of `swirl` (m/s) over the fluid in the gap's path (axis `across` of pos across it, from
        the roller's face) over U."""
        x, lay = pos[:, 0], self.layout
        h = pos[:, across] - lay.floor(x)
        inside = fluid & (x >= 0.0) & (x <= lay.gap_length) & (h >= 0.0) & (h <= lay.gap_width)
        ok = swirl is not None and inside.any() and self.rim_speed > 0.0
        self.swirl.append(float(swirl[inside].mean()) / self.rim_speed if ok else float("nan"))

    def finish(self, steps):
        metrics, series = self.inner.finish(steps)
        s = np.asarray(self.swirl)
        t = np.array([r[0] for r in self.inner.rows], dtype=float)
        w = t >= self.window_start - 1e-12
        metrics["swirl_ratio"] = float(np.nanmean(s[w])) if w.any() and np.isfinite(s[w]).any() else float("nan")
        series["swirl_ratio"] = s
        return metrics, series


@dataclass
class SlabSampler(GapSwirlSampler):
    """The section's sampler fed from the slab (module docstring): positions and velocities projected to (x, z),
    3D number-density volumes per unit depth; the swirl is the velocity along the circumference (y)."""

    re: float = 0.0
    n0: float = 0.0
    l0: float = 0.0
    depth: float = 0.0
    period: np.ndarray | None = None

    def sample(self, t, pos, vel, p, dirichlet, fluid):
        vol = particle_volumes(number_density_all(pos, self.re, self.period), fluid, self.n0, self.l0, 3) / self.depth
        self.record_swirl(pos, fluid, vel[:, 1], across=2)
        self.inner.sample(t, np.ascontiguousarray(pos[:, [0, 2]]), np.ascontiguousarray(vel[:, [0, 2]]), p,
                          dirichlet, fluid, volumes=vol)


def _window_start(sampler) -> float:
    """The measuring window's start (s) of a section sampler, through its wrappers."""
    while not hasattr(sampler, "window_start"):
        sampler = sampler.inner
    return float(sampler.window_start)


def slab_scene(section, cfg, layout, l0: float, rim_speed: float, kernel_constants):
    """The 3D slab SceneSetup from the section's SceneSetup (2D particles, zones, sampler); kernel_constants =
    (re_n in m, n0 of the 3D lattice at re_n)."""
    layers = cfg.scene.slab_layers
    depth = layers * l0
    n2 = section.pos.shape[0]
    pos = extrude(section.pos, layers, l0)
    ptype = np.tile(section.ptype, layers)
    roller = np.flatnonzero(np.tile(roller_mask(section.pos, section.ptype, layout), layers))
    walls = None
    if rim_speed > 0.0:
        walls = SlidingSurface(index=roller, reference=pos[roller].copy(), velocity=np.array([0.0, rim_speed, 0.0]),
                               ramp_time=SPIN_UP)
    g = float(np.linalg.norm(section.gravity))
    period = np.array([0.0, depth, 0.0])
    re, n0 = kernel_constants
    sampler = SlabSampler(section.sampler, re=re, n0=n0, l0=l0, depth=depth, period=period, rim_speed=rim_speed,
                          layout=layout,
                          window_start=_window_start(section.sampler))
    fields = {k: (np.tile(v, layers) if v.ndim == 1 else None) for k, v in (section.snapshot_fields or {}).items()}
    fields = {k: v for k, v in fields.items() if v is not None}
    fields["start_position"] = pos.copy()
    lo, hi = np.asarray(section.bbox_lo, dtype=float), np.asarray(section.bbox_hi, dtype=float)
    info = dict(section.info, slab_layers=layers, slab_depth_m=depth, particles_per_layer=n2,
                rim_speed_slab_m_s=rim_speed, model="3D periodic slab (scenes.seal_slab)")
    return replace(section, pos=pos, vel=np.zeros_like(pos), ptype=ptype, p0=np.tile(section.p0, layers),
                   bbox_lo=np.array([lo[0], 0.0, lo[1]]), bbox_hi=np.array([hi[0], depth, hi[1]]),
                   walls=walls, gravity=np.array([0.0, 0.0, -g]), sampler=sampler, snapshot_fields=fields,
                   period=(0.0, depth, 0.0), info=info, u_ref=max(section.u_ref, rim_speed))
