"""The seal gap's 2.5D section (`seal_gap` with scene.swirl = true): the 2D meridional section that also carries the
mud's circumferential velocity w, the swirl the turning roller drags along (docs/seal.md).

Where the gap is a thin annulus (w / R = 0.04 at the default design) and the flow is the same all round the
circumference, w is a scalar on the section's particles: moved with them, diffused by the implicit viscous step with
the section's matrix (the roller's wall particles, scenes.seal_slab.roller_mask, hold w = omega R after a cosine
spin-up, the collar and the housing w = 0), and its shear |grad w| added to the in-plane shear rate the rheology sees,
so a Bingham mud at Bn < 1 is yielded by the swirl (kernel.viscosity, kernel.shear_rate.swirl_shear_rate). It drops
what the 3D slab drops (the curvature and with it the centrifugal force, 3 % of the head here) and, beyond the slab,
any flow that varies along the circumference. Checked against the slab at one design point in docs/seal.md."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..kernel.motion import SwirlSurface
from .seal_slab import SPIN_UP, _window_start, roller_mask


@dataclass
class SwirlSectionSampler:
    """The section's sampler plus `swirl_ratio`: the gap mud's mean swirl over U (plane Couette flow: 0.5), as the
    slab's (scenes.seal_slab.SlabSampler)."""

    inner: object
    rim_speed: float
    gap: tuple
    """(x0, x1, y0, y1) of the gap (m): where the swirl ratio is measured."""
    window_start: float

    def __post_init__(self):
        self.swirl: list[float] = []

    def __getattr__(self, name):  # rows, zone_rows, profiles of the section's sampler
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def sample(self, t, pos, vel, p, dirichlet, fluid, swirl=None):
        x0, x1, y0, y1 = self.gap
        inside = fluid & (pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] >= y0) & (pos[:, 1] <= y1)
        ok = swirl is not None and inside.any() and self.rim_speed > 0.0
        self.swirl.append(float(swirl[inside].mean()) / self.rim_speed if ok else float("nan"))
        self.inner.sample(t, pos, vel, p, dirichlet, fluid)

    def finish(self, steps):
        metrics, series = self.inner.finish(steps)
        s = np.asarray(self.swirl)
        t = np.array([r[0] for r in self.inner.rows], dtype=float)
        w = t >= self.window_start - 1e-12
        metrics["swirl_ratio"] = float(np.nanmean(s[w])) if w.any() and np.isfinite(s[w]).any() else float("nan")
        series["swirl_ratio"] = s
        return metrics, series


def swirl_section(section, layout, rim_speed: float):
    """The 2.5D SceneSetup from the section's: the roller's walls turning at `rim_speed` (m/s) after SPIN_UP s,
    the swirl ratio sampled in the gap."""
    roller = np.flatnonzero(roller_mask(section.pos, section.ptype))
    sampler = SwirlSectionSampler(section.sampler, rim_speed=rim_speed,
                                  gap=(0.0, layout.gap_length, 0.0, layout.gap_width),
                                  window_start=_window_start(section.sampler))
    info = dict(section.info, model="2.5D section with swirl (scenes.seal_swirl)", roller_wall_particles=roller.size)
    # u_ref stays the section's: the swirl moves no particle in the plane, so it sets no Courant limit
    return replace(section, swirl=SwirlSurface(index=roller, speed=rim_speed, ramp_time=SPIN_UP), sampler=sampler,
                   info=info)
