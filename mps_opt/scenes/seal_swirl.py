"""The seal gap's 2.5D section (`seal_gap` with scene.swirl = true): the 2D meridional section that also carries the
mud's circumferential velocity w, the swirl the turning roller drags along (docs/seal.md).

Where the gap is a thin annulus (w / R = 0.04 at the default design) and the flow is the same all round the
circumference, w is a scalar on the section's particles: moved with them, diffused by the implicit viscous step with the
section's matrix (the roller's wall particles, scenes.seal_slab.roller_mask, hold w = omega R after a cosine spin-up,
the collar and the housing w = 0), and its shear |grad w| added to the in-plane shear rate the rheology sees
(kernel.viscosity, kernel.shear_rate), so a Bingham mud in the gap is yielded by the swirl at any speed: the swirl's
shear stress is uniform across a thin gap, so it is at least tau_y everywhere once the roller turns, and
Bn = tau_y w / (mu_p U) sets the apparent viscosity mu_p (1 + Bn). It drops what the 3D slab drops (the curvature and with it the centrifugal
force, 3 % of the head here) and, beyond the slab, any flow that varies along the circumference. A labyrinth's faces
turn at the one rim speed omega R (a stepped path's 1.5 mm rises change the face's radius, and so its speed, by 2 % per
step at R = 70 mm: dropped like the curvature). Checked against the
slab at one design point in docs/seal.md."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..kernel.motion import SwirlSurface
from .seal_slab import SPIN_UP, GapSwirlSampler, _window_start, roller_mask


class SwirlSectionSampler(GapSwirlSampler):
    """The section's sampler plus the swirl ratio of the 2.5D section's carried swirl (the run passes `swirl=`)."""

    def sample(self, t, pos, vel, p, dirichlet, fluid, swirl=None):
        self.record_swirl(pos, fluid, swirl, across=1)
        self.inner.sample(t, pos, vel, p, dirichlet, fluid)


def swirl_section(section, layout, rim_speed: float, axis: float | None = None):
    """The 2.5D SceneSetup from the section's: the roller's walls turning at `rim_speed` (m/s) after SPIN_UP s,
    the swirl ratio sampled in the gap; `axis` (m, the roller axis' height in the section) adds the swirl's
    curvature terms (kernel.motion.SwirlSurface.axis), None drops them."""
    roller = np.flatnonzero(roller_mask(section.pos, section.ptype, layout))
    sampler = SwirlSectionSampler(section.sampler, rim_speed=rim_speed, layout=layout,
                                  window_start=_window_start(section.sampler))
    info = dict(section.info, model="2.5D section with swirl (scenes.seal_swirl)", roller_wall_particles=roller.size,
                swirl_axis_m=axis)
    # u_ref stays the section's: the swirl moves no particle in the plane, so it sets no Courant limit
    return replace(section, swirl=SwirlSurface(index=roller, speed=rim_speed, ramp_time=SPIN_UP, axis=axis),
                   sampler=sampler, info=info)
