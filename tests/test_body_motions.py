"""Several bodies with their own rigid motion (kernel.motion.BodyMotions): exact shapes, omega x r velocities
through the kernel, and a Verlet-list check that cannot miss a body sliding past the fluid."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mps_opt.config import resolve
from mps_opt.geometry.solids import Cylinder
from mps_opt.geometry.walls import wall_particles
from mps_opt.kernel.motion import BodyMotions, RigidMotion
from mps_opt.kernel.neighbours import max_displacement
from mps_opt.kernel.particles import FLUID
from mps_opt.kernel.timestep import _ensure_list, advance, initial_state
from mps_opt.run import kernel_setup
from mps_opt.scenes.geometry import box_tank, wall_layers


def _pair_distances(x):
    return np.linalg.norm(x[:, None] - x[None], axis=-1)


def _omega_cross_r(omega, axis, centre, pos):
    r = pos - centre
    if pos.shape[1] == 2:
        return omega * np.stack([-r[:, 1], r[:, 0]], axis=1)
    return omega * np.cross(axis / np.linalg.norm(axis), r)


def _two_discs_in_a_tank(l0=0.01):
    """2D tank 30 x 16 cells full of water with two solid discs (radius 3 l0) cut out of it, as wall + dummy
    particles on the same lattice: (pos, ptype, [(index, centre)] per disc)."""
    cfg = resolve("still_water", {"scene.dim": 2})
    k = cfg.kernel
    n_wall, n_dummy = wall_layers(k.re_number_density, k.re_gradient, k.re_laplacian)
    pos, ptype = box_tank(2, l0, (30,), 22, (30, 16), n_wall, n_dummy)
    centres = [np.array([8.0, 8.0]) * l0, np.array([22.0, 8.0]) * l0]
    discs = [Cylinder(origin=tuple(c), radius=3.0 * l0) for c in centres]
    keep = np.ones(pos.shape[0], dtype=bool)
    for d in discs:  # no fluid inside a disc
        keep &= ~((ptype == FLUID) & d.contains(pos))
    pos, ptype = pos[keep], ptype[keep]
    bodies = []
    for d, c in zip(discs, centres):
        bpos, btype = wall_particles(d, l0, (c - 4 * l0, c + 4 * l0), n_wall_layers=n_wall, n_dummy_layers=n_dummy)
        bodies.append((np.arange(pos.shape[0], pos.shape[0] + bpos.shape[0]), c))
        pos, ptype = np.concatenate([pos, bpos]), np.concatenate([ptype, btype])
    return cfg, pos, ptype, bodies


def test_two_counter_rotating_bodies_keep_their_shape_and_move_at_omega_cross_r():
    """Through the kernel: two discs in a water tank turning at +8 and -8 rad/s (cosine spin-up over 0.05 s) for
    120 steps. Every pair distance within a body is unchanged to round-off, each body's particles move at
    omega(t) x (r - centre) of their own body, and the fluid is never inside a disc."""
    l0 = 0.01
    cfg, pos, ptype, bodies = _two_discs_in_a_tank(l0)
    omegas = (8.0, -8.0)
    motions = BodyMotions(tuple(RigidMotion(index=idx, reference=pos[idx].copy(), centre=c, omega=om,
                                            ramp_time=0.05) for (idx, c), om in zip(bodies, omegas)))
    setup = kernel_setup(cfg, l0, 2, nu=1e-4)
    fluid = ptype == FLUID
    top = pos[fluid, 1].max() + 0.5 * l0
    p0 = np.where(fluid, setup.rho * 9.81 * (top - pos[:, 1]), 0.0)
    st = initial_state(pos, np.zeros_like(pos), ptype, setup, p0)
    d0 = [_pair_distances(pos[idx]) for idx, _ in bodies]
    for _ in range(120):
        st, info = advance(st, setup, 1e-3, walls=motions)
        assert info.ppe_converged
    for (idx, c), om, m, d in zip(bodies, omegas, motions.motions, d0):
        assert abs(m.angle(st.t)) > 0.7  # each disc has turned by more than 0.7 rad, opposite ways
        np.testing.assert_allclose(_pair_distances(st.pos[idx]), d, atol=1e-12)
        np.testing.assert_allclose(st.vel[idx], _omega_cross_r(m.angular_speed(st.t), None, c, st.pos[idx]),
                                   atol=1e-12)
    assert motions.motions[0].angle(st.t) == pytest.approx(-motions.motions[1].angle(st.t))
    for _, c in bodies:
        assert np.linalg.norm(st.pos[st.ptype == FLUID] - c, axis=1).min() > 3.0 * l0 - 0.5 * l0


def test_bodies_turn_about_inclined_axes_in_3d():
    """Two 3D bodies about different inclined axes: rigid at every time, velocity = omega(t) k x (r - c) (also
    the time derivative of the positions), and at(t) lists them in the order of `index`."""
    rng = np.random.default_rng(5)
    ref = rng.uniform(-1.0, 1.0, (30, 3))
    axes = (np.array([1.0, 1.0, 0.0]), np.array([0.0, -0.3, 1.0]))
    centres = (np.array([0.2, 0.0, 0.1]), np.array([-0.5, 0.4, 0.0]))
    idx = (np.arange(0, 12), np.arange(12, 30))
    motions = BodyMotions(tuple(RigidMotion(index=i, reference=ref[i], centre=c, omega=om, axis=a, ramp_time=0.2,
                                            ramp="cosine")
                                for i, c, a, om in zip(idx, centres, axes, (3.0, -5.0))))
    np.testing.assert_array_equal(motions.index, np.arange(30))
    h = 1e-6
    for t in (0.05, 0.3, 2.0):
        pos, vel = motions.at(t)
        fd = (motions.at(t + h)[0] - motions.at(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(vel, fd, rtol=1e-6, atol=1e-7)
        for i, c, a, m in zip(idx, centres, axes, motions.motions):
            np.testing.assert_allclose(_pair_distances(pos[i]), _pair_distances(ref[i]), atol=1e-12)
            np.testing.assert_allclose(vel[i], _omega_cross_r(m.angular_speed(t), a, c, pos[i]), atol=1e-12)
            # a point on the axis does not move
            on_axis = c + 0.7 * a / np.linalg.norm(a)
            np.testing.assert_allclose(m.carry(on_axis[None], 0.0, t)[0], on_axis, atol=1e-12)


def test_overlapping_bodies_are_refused():
    ref = np.zeros((4, 2))
    a = RigidMotion(index=np.array([0, 1]), reference=ref[:2], centre=np.zeros(2), omega=1.0)
    b = RigidMotion(index=np.array([1, 2]), reference=ref[:2], centre=np.zeros(2), omega=-1.0)
    with pytest.raises(ValueError, match="overlap"):
        BodyMotions((a, b))
    with pytest.raises(ValueError, match="RigidMotion"):
        BodyMotions(())


def test_carry_is_the_one_motion_or_none():
    """One body: carry = its RigidMotion's carry (a turning vessel keeps its lists); several: the identity."""
    rng = np.random.default_rng(1)
    ref = rng.uniform(-1.0, 1.0, (10, 2))
    m1 = RigidMotion(index=np.arange(5), reference=ref[:5], centre=np.zeros(2), omega=2.0)
    m2 = RigidMotion(index=np.arange(5, 10), reference=ref[5:], centre=np.ones(2), omega=-2.0)
    np.testing.assert_allclose(BodyMotions((m1,)).carry(ref, 0.1, 0.4), m1.carry(ref, 0.1, 0.4))
    np.testing.assert_array_equal(BodyMotions((m1, m2)).carry(ref, 0.1, 0.4), ref)


def test_a_body_sliding_past_fluid_forces_a_list_rebuild():
    """Why carry is not 'each body by its own motion': a wall row slides along x past a fixed fluid particle.
    Measured in each body's own frame nothing has moved (displacement 0: the list would be kept), yet a wall
    particle has come within the kernel radius of the fluid particle and is not in the old list. BodyMotions'
    check sees the slide and rebuilds, and the new list has the pair."""
    radius, skin = 1.0, 0.2
    setup = SimpleNamespace(skin=skin, list_radius=radius + skin, short_radius=radius + skin,
                            periodic=None)
    fluid = np.array([[0.0, 0.0]])
    row = np.stack([np.arange(1.6, 4.0, 0.5), np.full(5, 0.5)], axis=1)  # nearest wall particle 1.68 away
    still = np.array([[-5.0, 0.0]])  # a second body, so there are two motions
    pos0 = np.concatenate([fluid, row, still])
    slide = RigidMotion(index=np.arange(1, 6), reference=row, centre=np.zeros(2), velocity=np.array([-1.0, 0.0]))
    turn = RigidMotion(index=np.array([6]), reference=still, centre=still[0], omega=1.0)
    bodies = BodyMotions((slide, turn))
    lists, ref, built = _ensure_list(setup, pos0, None, None)
    assert 1 not in lists[1][lists[0][0]:lists[0][1]]
    t = 0.9  # the row has slid 0.9 along x: its first particle is now 0.86 from the fluid particle
    pos = pos0.copy()
    pos[bodies.index] = bodies.at(t)[0]
    assert np.linalg.norm(pos[1] - pos[0]) < radius
    per_body = ref.copy()
    per_body[bodies.index] = bodies.at(t)[0]  # what carrying each body by its own motion would give
    assert max_displacement(pos, per_body) == 0.0
    lists, _, rebuilt = _ensure_list(setup, pos, lists, ref, bodies, 0.0, t)
    assert rebuilt == 1
    assert 1 in lists[1][lists[0][0]:lists[0][1]]
