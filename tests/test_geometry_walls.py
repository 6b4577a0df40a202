"""Wall, dummy and fluid particles from solids (mps_opt.geometry.walls), and the issue's test: a fluid lattice
next to a flat, a curved (radius >= 5 l0) and a jointed wall keeps its number density within 3 % of n0.

Measured (re = 2.1 l0, every fluid particle within 2 l0 of the wall, kernel's number_density and n0): the
deviation is 0 to round-off (|n/n0 - 1| < 1e-13) on every case below, flat, tilted, curved in 2D and 3D, inside
and outside a cylinder, jointed (box corners, ring rib on a plane, weir and helical rib in a drum). That is by
construction, not luck: wall, dummy and fluid particles share one lattice and each lattice point is solid or
not by the sign of one distance, so a fluid particle sees the full lattice within its radius. What a curved
wall on a Cartesian lattice costs instead is a staircase surface, within half a spacing of the true one; and
any clearance gap > 0 between fluid and solid leaves holes (measured below: -16.8 % at gap l0/4)."""
import math

import numpy as np
import pytest

from scipy.spatial import cKDTree

from mps_opt.geometry import (Box, Complement, Cylinder, Difference, HelicalRib, Plane, RingRib, Tube, Union,
                              dummy_layers_for, fluid_particles, lattice_points, scene_particles, wall_particles)
from mps_opt.kernel.neighbours import build_neighbour_list
from mps_opt.kernel.operators import number_density
from mps_opt.kernel.particles import DUMMY, FLUID, WALL
from mps_opt.kernel.weights import lattice_constants

RE = 2.1  # number-density radius / l0 (the kernel's default)


def _density(pos, l0, re=RE):
    ns, ni = build_neighbour_list(pos, re * l0)
    return number_density(pos, ns, ni, re * l0)


def _measure(solid, bounds, l0=1.0, region=None, gap=0.0, re_max=3.1, n_wall_layers=1):
    """(n/n0 - 1 of the fluid particles within 2 l0 of the wall and re clear of the bounds, pos, ptype)."""
    pos, ptype = scene_particles(solid, l0, bounds, region=region, gap=gap, re_max=re_max,
                                 n_wall_layers=n_wall_layers)
    assert len(np.unique(pos, axis=0)) == len(pos), "doubled particles"
    n0 = lattice_constants(RE, pos.shape[1], l0).n0
    n = _density(pos, l0)
    lo, hi = (np.asarray(b, float) for b in bounds)
    clear = np.all((pos > lo + RE * l0) & (pos < hi - RE * l0), axis=1)
    near = (ptype == FLUID) & (solid.distance(pos) < 2 * l0) & clear
    assert near.sum() > 0
    return n[near] / n0 - 1.0, pos, ptype


R2 = 5.3  # cylinder radius / l0 (>= 5), off the lattice so the staircase is irregular
L = 1.0

CASES = {
    # flat
    "flat_2d": (Plane((0.0, 0.0), (0.0, 1.0)), ((-8, -8), (8, 8)), None),
    "flat_3d": (Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), ((-6, -6, -6), (6, 6, 6)), None),
    "flat_tilted_2d": (Plane((0.1, 0.2), (1.0, 2.0)), ((-9, -9), (9, 9)), None),
    "flat_tilted_3d": (Plane((0.1, 0.2, 0.3), (1.0, 2.0, 2.0)), ((-7, -7, -7), (7, 7, 7)), None),
    # curved, radius >= 5 l0
    "curved_inside_2d": (Tube((0.0, 0.0), R2, R2 + 5), ((-11, -11), (11, 11)), Cylinder((0.0, 0.0), R2)),
    "curved_outside_2d": (Cylinder((0.3, -0.2), 5.0), ((-12, -12), (12, 12)), None),
    "curved_inside_3d": (Tube((0.0, 0.0, 0.0), R2, R2 + 5), ((-11, -11, -5), (11, 11, 5)),
                         Cylinder((0.0, 0.0, 0.0), R2)),
    "curved_bore_3d": (~Cylinder((0.0, 0.0, 0.0), 6.1, axis=(0.0, 1.0, 0.0)), ((-9, -4, -9), (9, 4, 9)), None),
    "curved_tilted_3d": (Cylinder((0.0, 0.0, 0.0), 5.2, axis=(1.0, 2.0, 2.0)), ((-10, -10, -10), (10, 10, 10)),
                         None),
    # jointed
    "box_corner_2d": (Difference(Box((5.0, 5.0), (20.0, 20.0)), Box((6.0, 6.0), (12.0, 12.0))),
                      ((-5, -5), (15, 15)), Box((6.0, 6.0), (12.0, 12.0))),
    "box_corner_3d": (Difference(Box((3.0, 3.0, 3.0), (14.0, 14.0, 14.0)), Box((4.0, 4.0, 4.0), (8.0, 8.0, 8.0))),
                      ((-4, -4, -4), (10, 10, 10)), Box((4.0, 4.0, 4.0), (8.0, 8.0, 8.0))),
    "plane_ring_rib_3d": (Union(Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                                RingRib((0.0, 0.0, 1.5), radius=6.0, height=2.0, width=3.0)),
                          ((-10, -10, -5), (10, 10, 7)), None),
    "drum_weir_3d": (Union(Tube((0.0, 0.0, 0.0), 7.2, 12.0), RingRib((0.0, 0.0, 0.0), radius=7.2, height=2.0,
                                                                     width=2.5)),
                     ((-12, -12, -5), (12, 12, 5)), Cylinder((0.0, 0.0, 0.0), 7.2)),
    "drum_helical_rib_3d": (Union(Tube((0.0, 0.0, 0.0), 7.2, 12.0),
                                  HelicalRib((0.0, 0.0, 0.0), radius=7.2, pitch=5.0, height=2.0, width=2.0)),
                            ((-12, -12, -6), (12, 12, 6)), Cylinder((0.0, 0.0, 0.0), 7.2)),
    "tilted_box_on_plane_2d": (Union(Plane((0.0, 0.0), (0.0, 1.0)), Box((0.0, 1.0), (4.0, 4.0), axis=(0.5, 1.0))),
                               ((-10, -6), (10, 10)), None),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_number_density_next_to_walls_is_within_3_percent_of_n0(case):
    """Every fluid particle within 2 l0 of the wall: |n/n0 - 1| <= 3 % (issue); measured 0 to round-off, which
    the second assert holds to, so a change that opens holes or doubles particles shows at once."""
    solid, bounds, region = CASES[case]
    err, _, _ = _measure(solid, bounds, L, region=region)
    assert np.abs(err).max() <= 0.03, f"{case}: n/n0 - 1 in [{err.min():.4f}, {err.max():.4f}]"
    assert np.abs(err).max() < 1e-12, f"{case}: n/n0 - 1 in [{err.min():.2e}, {err.max():.2e}]"


@pytest.mark.parametrize("case", ["flat_2d", "curved_inside_2d", "curved_bore_3d", "box_corner_3d",
                                  "drum_weir_3d"])
def test_wall_particles_have_the_full_support_too(case):
    """With dummy_layers_for(re) dummy layers every wall particle facing the fluid (within re of a fluid
    particle, re clear of the bounds) also sees n = n0."""
    solid, bounds, region = CASES[case]
    pos, ptype = scene_particles(solid, L, bounds, region=region, re_max=RE)
    n = _density(pos, L)
    lo, hi = (np.asarray(b, float) for b in bounds)
    clear = np.all((pos > lo + RE) & (pos < hi - RE), axis=1)
    facing = cKDTree(pos[ptype == FLUID]).query(pos)[0] < RE * L
    walls = (ptype == WALL) & clear & facing
    assert walls.sum() > 0
    assert np.allclose(n[walls], lattice_constants(RE, pos.shape[1]).n0, rtol=1e-12)


def test_a_finite_tube_gets_an_outer_skin_and_a_complement_does_not():
    """Every surface of a solid inside the bounds gets a wall layer: a drum as Tube(R, R + 6 l0) also has one on
    its outside face, ~Cylinder(R) only the layers within the dummy depth of the bore."""
    bounds = ((-14, -14), (14, 14))
    pos_t, type_t = wall_particles(Tube((0.0, 0.0), R2, R2 + 6), L, bounds, re_max=RE)
    pos_c, type_c = wall_particles(~Cylinder((0.0, 0.0), R2), L, bounds, re_max=RE)
    assert isinstance(~Cylinder((0.0, 0.0), R2), Complement)
    r_t, r_c = np.hypot(*pos_t.T), np.hypot(*pos_c.T)
    assert np.any((type_t == WALL) & (r_t > R2 + 5))
    assert r_c.max() < R2 + 1 + dummy_layers_for(RE) + 1e-9
    inner_t = r_t < R2 + 4
    assert {tuple(p) for p in pos_t[inner_t]} == {tuple(p) for p in pos_c}


def test_a_gap_between_fluid_and_curved_wall_leaves_holes():
    """Measured inside a 2D cylinder of radius 5.3 l0: gap l0/4 -> min n/n0 - 1 = -16.8 %, gap l0/2 -> -33.6 %
    (each lost lattice neighbour at l0 costs w(l0) / n0 = 1.1 / 6.54); hence gap = 0 is the default. On a
    lattice-aligned flat wall the first fluid layer is l0/2 out and gap l0/2 changes nothing."""
    solid, bounds, region = CASES["curved_inside_2d"]
    for gap, expected in ((0.25, -0.168), (0.5, -0.336)):
        err, _, _ = _measure(solid, bounds, L, region=region, gap=gap)
        assert err.min() == pytest.approx(expected, abs=5e-4)
    err, _, _ = _measure(*CASES["flat_2d"][:2], L, gap=0.5)
    assert np.abs(err).max() < 1e-12


def test_lattice_is_the_scenes_cell_centre_lattice_and_aligned_walls_are_exact():
    """Default origin l0/2: the points of scenes/geometry.py; a floor on a lattice plane gets its wall layer at
    -l0/2 and its dummy layers below, each a full row."""
    l0 = 0.01
    pts = lattice_points(l0, ((0.0, 0.0), (0.1, 0.05)))
    assert pts.shape == (10 * 5, 2)
    assert np.allclose(pts[:, 0] / l0 - 0.5, np.round(pts[:, 0] / l0 - 0.5), atol=1e-9)
    assert np.allclose(pts.min(axis=0), [0.005, 0.005])
    floor = Plane((0.0, 0.0), (0.0, 1.0))
    pos, ptype = wall_particles(floor, l0, ((0.0, -0.1), (0.1, 0.1)), re_max=3.1)
    layers = np.round(pos[:, 1] / l0 - 0.5).astype(int)
    assert sorted(set(layers)) == [-5, -4, -3, -2, -1]  # 1 wall + ceil(3.1) = 4 dummy layers
    assert np.all(ptype[layers == -1] == WALL) and np.all(ptype[layers < -1] == DUMMY)
    assert np.bincount(-layers)[1:].tolist() == [10] * 5
    pos2, ptype2 = wall_particles(floor, l0, ((0.0, -0.1), (0.1, 0.1)), n_dummy_layers=2, n_wall_layers=2)
    assert sorted(set(np.round(pos2[:, 1] / l0 - 0.5).astype(int))) == [-4, -3, -2, -1]
    assert (ptype2 == WALL).sum() == 20 and (ptype2 == DUMMY).sum() == 20


def test_box_tank_matches_the_scenes_tank_near_the_fluid():
    """A 2D tank as Box minus Box gives the fluid, walls and dummies of scenes.geometry.box_tank (2 wall + 2 dummy
    layers) at every point within the largest radius of the fluid; only the far outer corners differ (distance
    layers are round there, box_tank's square)."""
    from mps_opt.scenes.geometry import box_tank

    l0, nx, nz, top = 1.0, 10, 6, 9
    ref_pos, ref_type = box_tank(2, l0, (nx,), top, (nx, nz), 2, 2)
    solid = ~Box((nx / 2, top / 2 + 1), (nx, top + 2))  # open-topped tank: everything but its inside
    region = Box((nx / 2, nz / 2), (nx, nz))
    pos, ptype = scene_particles(solid, l0, ((-4, -4), (nx + 4, top)), region=region, n_wall_layers=2,
                                 n_dummy_layers=2)
    fluid = pos[ptype == FLUID]
    assert {tuple(p) for p in fluid} == {tuple(p) for p in ref_pos[ref_type == FLUID]}

    def near(p):
        d = np.sqrt(((p[:, None, :] - fluid[None, :, :]) ** 2).sum(axis=-1)).min(axis=1)
        return d < 3.1 * l0

    ours = {tuple(p): t for p, t in zip(pos[near(pos)], ptype[near(pos)])}
    theirs = {tuple(p): t for p, t in zip(ref_pos[near(ref_pos)], ref_type[near(ref_pos)])}
    assert set(ours) == set(theirs)
    differ = [p for p in ours if ours[p] != theirs[p]]
    assert sorted(differ) == [(-1.5, -1.5), (nx + 1.5, -1.5)]  # round corner: 2.12 l0 deep, a dummy here


def test_fluid_particles_alone_and_with_a_region():
    l0 = 1.0
    drum = Tube((0.0, 0.0), R2, R2 + 4)
    inside = Cylinder((0.0, 0.0), R2)
    bounds = ((-10, -10), (10, 10))
    a = fluid_particles(l0, bounds, solid=drum, region=inside)
    b = fluid_particles(l0, bounds, region=inside)
    assert {tuple(p) for p in a} == {tuple(p) for p in b}
    assert np.all(np.hypot(*a.T) < R2)
    pos, ptype = scene_particles(drum, l0, bounds, region=inside, re_max=3.1)
    assert {tuple(p) for p in pos[ptype == FLUID]} == {tuple(p) for p in a}
    wp, wt = wall_particles(drum, l0, bounds, re_max=3.1)
    assert {tuple(p) for p in pos[ptype != FLUID]} == {tuple(p) for p in wp}
    # staircase: the fluid area differs from pi R^2 by the points within half a spacing of the surface
    assert abs(len(a) * l0**2 / (math.pi * R2**2) - 1.0) < 0.05


def test_dummy_layers_for_the_largest_radius():
    assert dummy_layers_for(2.1) == 3
    assert dummy_layers_for(3.1) == 4
    assert dummy_layers_for(3.0) == 3


BAD_CALLS = [
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 1.0, ((0, 0), (1, 1))), "n_dummy_layers or re_max"),
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 1.0, ((0, 0), (1, 1)), re_max=2.1, n_dummy_layers=2), "not both"),
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 0.0, ((0, 0), (1, 1)), re_max=2.1), "l0"),
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 1.0, ((0, 0, 0), (1, 1, 1)), re_max=2.1), "3D bounds"),
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 1.0, ((1, 0), (0, 1)), re_max=2.1), "lo < hi"),
    (lambda: wall_particles(Plane((0, 0), (0, 1)), 1.0, ((0, 0), (1, 1)), re_max=2.1, n_wall_layers=0),
     "n_wall_layers"),
    (lambda: fluid_particles(1.0, ((0, 0), (1, 1)), solid=Plane((0, 0), (0, 1)), gap=-1.0), "gap"),
    (lambda: fluid_particles(1.0, ((0, 0), (1, 1))), "solid, a region"),
    (lambda: dummy_layers_for(0.0), "re_max"),
]


@pytest.mark.parametrize("call,words", BAD_CALLS, ids=[w for _, w in BAD_CALLS])
def test_bad_arguments_are_refused_with_one_line(call, words):
    with pytest.raises(ValueError, match=words) as info:
        call()
    assert "\n" not in str(info.value)
