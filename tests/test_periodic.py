"""Periodic boxes (kernel.neighbours.build_lists / kernel.weights.offset with `period`): the lists equal a
brute-force minimum-image search, a periodic lattice has n = n0 across the seam, a periodic run does not see
where its seam is, and a gravity-driven film on a periodic incline reaches the Nusselt profile."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mps_opt.config import resolve
from mps_opt.kernel import operators as ops
from mps_opt.kernel.neighbours import build_lists, check_period
from mps_opt.kernel.particles import DUMMY, FLUID, WALL
from mps_opt.kernel.timestep import advance, initial_state
from mps_opt.kernel.weights import lattice_constants
from mps_opt.run import kernel_setup
from mps_opt.scenes.geometry import wall_layers


def _rows(start, idx, i):
    return set(idx[start[i]:start[i + 1]].tolist())


def test_periodic_lists_equal_brute_force_minimum_image():
    rng = np.random.default_rng(3)
    period = np.array([0.0, 1.3, 1.1])
    pos = rng.uniform([0.0, -2.0, 0.0], [2.0, 3.0, 1.1], size=(1500, 3))  # unwrapped along y: -2..3
    radius = 0.35
    ns, ni, ss, si = build_lists(pos, radius, 0.2, period)
    box = np.array([1e6, 1.3, 1.1])
    tree = cKDTree(np.mod(pos, box), boxsize=box)
    for i in range(0, 1500, 7):
        want = set(tree.query_ball_point(np.mod(pos[i], box), radius - 1e-12)) - {i}
        assert _rows(ns, ni, i) == want
        short = set(tree.query_ball_point(np.mod(pos[i], box), 0.2 - 1e-12)) - {i}
        assert _rows(ss, si, i) == short
        row = ni[ns[i]:ns[i + 1]]
        assert np.all(np.diff(row) > 0)  # ascending: thread-independent sums, sorted CSR rows


def test_period_shorter_than_three_radii_or_along_x_is_refused():
    with pytest.raises(ValueError, match="axis 1"):
        check_period(np.array([0.0, 0.9]), 0.35)
    with pytest.raises(ValueError, match="along x"):
        check_period(np.array([1.0, 0.0]), 0.35)


@pytest.mark.parametrize("dim", [2, 3])
def test_periodic_lattice_has_n0_across_the_seam(dim):
    """Lattice identity: in a lattice periodic along y (and z) every particle away from the x ends, seam included,
    has exactly the perfect-lattice number density."""
    l0, re = 1.0, 2.1
    m = 12
    axes = [np.arange(10)] + [np.arange(m)] * (dim - 1)
    pos = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim).astype(float) * l0
    pos[:, 1] += 0.5  # the seam y = 0 runs between two rows
    period = np.array([0.0] + [m * l0] * (dim - 1))
    ns, ni, ss, si = build_lists(pos, re + 0.3, re, period)
    n = ops.number_density(pos, ss, si, re, period)
    inner = (pos[:, 0] >= 3) & (pos[:, 0] <= 6)
    assert np.allclose(n[inner], lattice_constants(re, dim, l0).n0, rtol=0, atol=1e-12)


def _film(l0=0.001, depth=10, cells=12, slope_g=2.0, nu=1e-3):
    """2D film on a floor (x < 0 walls), periodic along y (the down-slope direction), gravity -x plus slope_g
    along +y: (pos, ptype, setup)."""
    n_wall, n_dummy = wall_layers(2.1, 2.1, 3.1)
    xs = np.arange(-(n_wall + n_dummy), depth)
    grid = np.stack(np.meshgrid(xs, np.arange(cells), indexing="ij"), axis=-1).reshape(-1, 2).astype(float)
    ptype = np.where(grid[:, 0] >= 0, FLUID, np.where(grid[:, 0] >= -n_wall, WALL, DUMMY)).astype(np.int8)
    pos = (grid + 0.5) * l0
    cfg = resolve("still_water", {"scene.dim": 2, "fluid.nu": nu})
    setup = kernel_setup(cfg, l0, 2, nu, gravity=np.array([-9.81, slope_g]), period=(0.0, cells * l0))
    return pos, ptype, setup


def _run(pos, ptype, setup, steps, dt):
    st = initial_state(pos, np.zeros_like(pos), ptype, setup)
    for _ in range(steps):
        st, _ = advance(st, setup, dt)
    return st


def test_a_periodic_run_does_not_see_its_seam():
    """Translation invariance: shifting every particle by a third of the period (so the seam falls elsewhere in
    the fluid) gives the same flow, to round-off, after 40 steps of film flow across the seam."""
    pos, ptype, setup = _film()
    L = setup.period[1]
    a = _run(pos, ptype, setup, 40, 2e-4)
    shifted = pos.copy()
    shifted[:, 1] = np.mod(shifted[:, 1] + L / 3.0, L)
    b = _run(shifted, ptype, setup, 40, 2e-4)
    moved = np.mod(a.pos[:, 1] + L / 3.0 - b.pos[:, 1] + 0.5 * L, L) - 0.5 * L
    assert np.abs(moved).max() < 1e-12
    assert np.abs(a.pos[:, 0] - b.pos[:, 0]).max() < 1e-12
    assert np.abs(a.p - b.p).max() < 1e-8 * np.abs(a.p).max()
    assert np.abs(a.vel[ptype == FLUID, 1]).max() > 0.0


def test_film_on_a_periodic_incline_reaches_the_nusselt_profile():
    """Gravity-driven film of depth H: u(x) = (g_s / nu) (H x - x^2 / 2) from the wall (Nusselt; x = 0 half a
    spacing below the first fluid row), after 6 H^2/nu, while the film leaves the periodic box and re-enters
    ~20 times. The shape (u minus its offset) is within 2 % of u_max; the offset is the slip of MPS's
    zero-velocity wall layers (the wall particles below the surface act as a no-slip plane inside the wall):
    measured slip length 0.64 l0 here, asserted between 0 and l0."""
    l0, depth, g_s, nu = 0.001, 10, 2.0, 1e-3
    pos, ptype, setup = _film(l0, depth, 12, g_s, nu)
    H = depth * l0
    dt = 2e-4  # explicit viscous number nu dt / l0^2 = 0.2
    st = _run(pos, ptype, setup, int(6 * H * H / nu / dt), dt)
    fluid = ptype == FLUID
    rows = np.round(st.pos[fluid, 0] / l0 - 0.5).astype(int)
    u = st.vel[fluid, 1]
    assert sorted(set(rows.tolist())) == list(range(depth))  # no particle left its row or the box
    got = np.array([u[rows == r].mean() for r in range(depth)])
    xr = (np.arange(depth) + 0.5) * l0
    exact = g_s / nu * (H * xr - xr**2 / 2)
    u_max = g_s * H * H / (2 * nu)
    offset = float(np.mean(got - exact))
    shape = np.abs(got - exact - offset).max() / u_max
    slip = offset / (g_s * H / nu)  # u(0) / wall shear rate
    print(f"Nusselt film: shape error {shape:.4f} u_max, slip length {slip / l0:.2f} l0")
    assert shape < 0.02
    assert 0.0 < slip < l0
