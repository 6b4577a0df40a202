"""The curvature of a 2.5D section's swirl (kernel.motion.SwirlSurface.axis, kernel.timestep.advance): the
centrifugal acceleration w^2/r and the angular momentum r w a fluid ring keeps.

A layer of fluid in a tank below a rotation axis, everything (fluid and walls) swirling at the same w0 out of the
plane, is in equilibrium: uniform w0 has no shear, so the viscous step keeps it, and nothing moves in the plane.
Its pressure is then the rotating fluid's: dp/dy = -rho (g + w0^2 / r), r = A - y, so
p(y) = rho g (y_s - y) + rho w0^2 ln((A - y) / (A - y_s)) below the surface y_s (the top particle row, whose
free-surface particles carry the PPE's p = 0; measured: the flat layer's pressure is 1.6 % above rho g (y_s - y)
and the swirling one's 0.03 % above its exact value, against 2.7 % and 4.9 % below with y_s half a spacing
higher, so the row is the kernel's surface). With the axis 2 depths above
the bottom and w0^2/r = 1-2 g, the centrifugal part is 60 % of the bottom pressure: a kernel that drops it (axis
None) measures the plain hydrostatic pressure instead."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mps_opt.config import resolve
from mps_opt.kernel.motion import SwirlSurface
from mps_opt.kernel.particles import FLUID
from mps_opt.kernel.timestep import advance, initial_state
from mps_opt.run import kernel_setup
from mps_opt.scenes.geometry import box_tank, wall_layers

L0, DEPTH_CELLS, WIDTH_CELLS = 0.0025, 16, 24
DEPTH = DEPTH_CELLS * L0
AXIS = 2.0 * DEPTH            # the axis height above the tank's bottom row (y = 0)
W0, G, RHO = 0.9, 9.81, 1000.0


def swirling_layer(axis, steps=600, dt=2e-4, nu=1e-4):
    """The layer after `steps` steps (0.12 s, 5 periods of its slosh mode): mean pressure of the fluid rows below
    mid-depth over the last third, and the exact rotating-fluid value at their mean height; also the swirl."""
    cfg = resolve("still_water", {"scene.dim": 2, "fluid.viscosity_scheme": "implicit"})
    k = cfg.kernel
    n_wall, n_dummy = wall_layers(k.re_number_density, k.re_gradient, k.re_laplacian)
    pos, ptype = box_tank(2, L0, (WIDTH_CELLS,), DEPTH_CELLS + 4, (WIDTH_CELLS, DEPTH_CELLS), n_wall, n_dummy)
    setup = kernel_setup(cfg, L0, 2, nu=nu)
    fluid = ptype == FLUID
    top = pos[fluid, 1].max()  # y_s: the surface particles' row, where the PPE holds p = 0
    p0 = np.where(fluid, RHO * G * (top - pos[:, 1]), 0.0)  # plain hydrostatics: the PPE must find the rest
    walls = SwirlSurface(index=np.flatnonzero(~fluid), speed=W0, axis=axis)
    st = initial_state(pos, np.zeros_like(pos), ptype, setup, p0, swirl=np.full(len(pos), W0))
    lower = fluid & (pos[:, 1] < 0.5 * DEPTH) & (pos[:, 0] > 3 * L0) & (pos[:, 0] < (WIDTH_CELLS - 3) * L0)
    means = []
    for i in range(steps):
        st, info = advance(st, setup, dt, swirl_walls=walls)
        assert info.ppe_converged
        if i >= 2 * steps // 3:
            means.append(st.p[lower].mean())
    y = pos[lower, 1].mean()
    exact = RHO * G * (top - y) + RHO * W0**2 * math.log((AXIS - y) / (AXIS - top))
    return float(np.mean(means)), exact, RHO * G * (top - y), st, pos


@pytest.fixture(scope="module")
def curved():
    return swirling_layer(AXIS)


def test_a_swirling_layer_has_the_rotating_fluids_pressure(curved):
    """The lower half's mean pressure within 3 % of rho g (y_s - y) + rho w0^2 ln((A - y)/(A - y_s)), whose
    centrifugal part is 0.6 of it; dropping the curvature (axis None) gives the hydrostatic value instead, within
    the same 3 %, and misses the rotating one by more than 10 times that."""
    p, exact, hydro, _, _ = curved
    assert exact > 1.5 * hydro
    assert p == pytest.approx(exact, rel=0.03), (p, exact, hydro)
    p_flat, _, hydro_flat, _, _ = swirling_layer(None)
    assert p_flat == pytest.approx(hydro_flat, rel=0.03), (p_flat, hydro_flat)
    assert abs(p_flat - exact) > 10 * 0.03 * exact


def test_a_ring_that_moves_radially_keeps_its_angular_momentum():
    """The layer settles under the centrifugal load it did not start with (its particles move radially by up to
    half a spacing), and each particle's swirl follows r w = const: with a viscosity too small to mix the swirl
    between neighbours over the run (sqrt(nu t) = 0.1 mm against l0 = 2.5 mm) r w stays within 1e-3 of its start
    at every particle while w itself changes by more than 5 times that."""
    _, _, _, st, pos0 = swirling_layer(AXIS, steps=300, nu=1e-7)
    fluid = st.ptype == FLUID
    w = st.swirl[fluid]
    rw = (AXIS - st.pos[fluid, 1]) * w / ((AXIS - pos0[fluid, 1]) * W0)
    assert np.abs(w / W0 - 1.0).max() > 5e-3
    assert np.abs(rw - 1.0).max() < 1e-3
