"""Signed-distance solids (mps_opt.geometry.solids): analytic distances, placement, booleans, validation."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from mps_opt.geometry.solids import (Box, Cylinder, Difference, HelicalRib, Intersection, Plane, RingRib, Tube,
                                     Union, frame)
from mps_opt.kernel.params import ConfigError

RNG = np.random.default_rng(7)


def test_frame_is_a_right_handed_rotation_taking_z_to_the_axis():
    for axis in [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0.3, -0.4, 0.866), (1, 1, 1)]:
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        r = frame(tuple(a))
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        assert np.allclose(r[:, 2], a, atol=1e-12)
    assert np.allclose(frame((0.0, 0.0, 1.0)), np.eye(3))


def test_box_distance_2d_3d_and_turned():
    b = Box((1.0, 2.0), (2.0, 4.0))
    pts = np.array([[1.0, 2.0], [1.0, 2.5], [3.0, 2.0], [3.0, 5.0], [1.5, 0.0]])
    assert np.allclose(b.distance(pts), [-1.0, -1.0, 1.0, math.hypot(1.0, 1.0), 0.0])
    c = Box((0.0, 0.0, 0.0), (2.0, 2.0, 6.0))
    assert np.allclose(c.distance([[0, 0, 0], [0, 0, 4], [2, 2, 3]]), [-1.0, 1.0, math.sqrt(2.0)])
    turned = Box((0.0, 0.0, 0.0), (2.0, 2.0, 6.0), axis=(1.0, 0.0, 0.0))  # long side now along x
    assert np.allclose(turned.distance([[4, 0, 0], [0, 0, 2]]), [1.0, 1.0])
    assert turned.axis == (1.0, 0.0, 0.0)


def test_plane_normal_is_normalised_and_points_out_of_the_solid():
    p = Plane((0.0, 1.0), (0.0, 5.0))
    assert p.normal == (0.0, 1.0)
    assert np.allclose(p.distance([[3.0, 0.0], [3.0, 4.0]]), [-1.0, 3.0])
    tilted = Plane((0.0, 0.0, 0.0), (1.0, 1.0, 0.0))
    assert tilted.distance([[1.0, 1.0, 7.0]])[0] == pytest.approx(math.sqrt(2.0))


def test_cylinder_distance_inside_and_outside():
    """Infinite and finite cylinders, a tilted one, and the 2D disc, against hand-computed distances."""
    inf = Cylinder((0.0, 0.0, 0.0), 2.0)
    assert np.allclose(inf.distance([[0, 0, 9], [1, 0, -5], [3, 4, 0]]), [-2.0, -1.0, 3.0])
    fin = Cylinder((0.0, 0.0, 1.0), 2.0, length=4.0)  # z in [-1, 3]
    pts = [[0, 0, 1], [0, 0, 2.5], [1.5, 0, 1], [0, 0, 5], [5, 0, 1], [5, 0, 7]]
    assert np.allclose(fin.distance(pts), [-2.0, -0.5, -0.5, 2.0, 3.0, 5.0])
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    tilt = Cylinder((1.0, 1.0, 1.0), 1.5, axis=(1.0, 2.0, 2.0))
    x = RNG.uniform(-4, 4, size=(200, 3))
    rel = x - 1.0
    radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    assert np.allclose(tilt.distance(x), radial - 1.5)
    disc = Cylinder((1.0, -1.0), 3.0)
    assert np.allclose(disc.distance([[1, -1], [4, 3], [1, 1]]), [-3.0, 2.0, -1.0])


def test_tube_and_annulus():
    t = Tube((0.0, 0.0, 0.0), 2.0, 3.0, length=2.0)  # z in [-1, 1]
    assert np.allclose(t.distance([[2.5, 0, 0], [0, 0, 0], [4, 0, 0], [2.5, 0, 3], [0, 2.2, 0.5]]),
                       [-0.5, 2.0, 1.0, 2.0, -0.2])
    ring = Tube((0.0, 0.0), 5.0, 6.0)
    assert np.allclose(ring.distance([[0, 0], [5.5, 0], [0, -7]]), [5.0, -0.5, 1.0])


def test_ring_rib_inward_and_outward():
    """A weir of radial height 1 and axial width 2 on a drum of bore 5 (r in [4, 5]) and on a shaft (r in [5, 6])."""
    inward = RingRib((0.0, 0.0, 3.0), radius=5.0, height=1.0, width=2.0)
    assert np.allclose(inward.distance([[4.5, 0, 3], [3, 0, 3], [4.5, 0, 5], [0, 3.0, 5.0], [4.9, 0, 3]]),
                       [-0.5, 1.0, 1.0, math.hypot(1.0, 1.0), -0.1])
    outward = RingRib((0.0, 0.0, 0.0), radius=5.0, height=1.0, width=2.0, direction="outward")
    assert np.allclose(outward.distance([[5.5, 0, 0], [7, 0, 0], [5.5, 0, 0.9]]), [-0.5, 1.0, -0.1])


# ------------------------------------------------------------------------------------------ helical rib

R, H, W, P = 10.0, 2.0, 2.0, 6.0  # inward rib: r in [8, 10], width 2, pitch 6 -> width / radius 0.2
C = P / (2 * math.pi)


def _flank_distance(point, z1, c=C, lo=R - H, hi=R):
    """Reference: distance from `point` to the helicoid patch z = c theta + z1, lo <= rho <= hi (minimised)."""
    x0 = np.asarray(point, float)
    th0 = math.atan2(x0[1], x0[0])
    th0 += 2 * math.pi * round(((x0[2] - z1) / c - th0) / (2 * math.pi))

    def f(v):
        rho, th = v
        s = np.array([rho * math.cos(th), rho * math.sin(th), c * th + z1])
        return float(((s - x0) ** 2).sum())

    best = min((minimize(f, [np.clip(math.hypot(*x0[:2]), lo, hi), th0 + d], method="L-BFGS-B",
                         bounds=[(lo, hi), (None, None)], options={"ftol": 1e-15, "gtol": 1e-12})
                for d in (-0.2, 0.0, 0.2)), key=lambda r: r.fun)
    return math.sqrt(best.fun)


def _centre_line(phi, rho=R - H / 2, c=C):
    return np.array([rho * math.cos(phi), rho * math.sin(phi), c * phi])


@pytest.mark.parametrize("phi", [0.0, 0.7, 2.0, -3.0, 5.5])
def test_helical_rib_on_its_centre_line(phi):
    """On the centre line (radius 9, between the radial faces at 8 and 10) the nearest surface is a flank at
    (width/2) r / sqrt(r^2 + c^2); the reference minimises the distance to the flank helicoids."""
    rib = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W)
    x = _centre_line(phi)
    d = rib.distance(x[None, :])[0]
    ref = min(_flank_distance(x, +W / 2), _flank_distance(x, -W / 2), H / 2)
    assert d < 0
    assert d == pytest.approx(-ref, abs=1e-5 * W)  # measured 2.5e-7
    low = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=1.0, width=W)  # radial faces at 0.5: exact
    assert low.distance(_centre_line(phi, rho=R - 0.5)[None, :])[0] == pytest.approx(-0.5, abs=1e-12)


@pytest.mark.parametrize("phi", [0.3, 4.0])
def test_helical_rib_off_its_centre_line(phi):
    """Radially beyond the base (in the drum wall): exactly r - R; radially inside the tip: exactly (R - H) - r;
    half-way between two turns: the distance to the nearer flank helicoid (reference minimised), within 1e-4
    (measured 1.0e-6)."""
    rib = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W)
    e = np.array([math.cos(phi), math.sin(phi), 0.0])
    on = _centre_line(phi)
    outside = on + 1.7 * e  # r = 10.7: 0.7 beyond the base face
    tip = on - 2.5 * e  # r = 6.5: 1.5 inside the tip face
    gap = on + np.array([0.0, 0.0, P / 2])  # mid-way to the next turn
    d = rib.distance(np.stack([outside, tip, gap]))
    assert d[0] == pytest.approx(0.7, abs=1e-12)
    assert d[1] == pytest.approx(1.5, abs=1e-12)
    ref = min(_flank_distance(gap, W / 2), _flank_distance(gap, P - W / 2))
    assert d[2] == pytest.approx(ref, rel=1e-4)
    assert ref == pytest.approx((P - W) / 2 * (R - H / 2) / math.hypot(R - H / 2, C), rel=1e-2)


def test_helical_rib_handedness_turns_and_axis():
    """Right-handed: the centre line rises turning anticlockwise seen from +axis; left-handed the other way; the
    hand does not depend on which way the axis points; turns bound the rib axially."""
    right = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W)
    left = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W, handedness="left")
    quarter_up = np.array([[0.0, R - H / 2, P / 4]])  # angle +90 deg, a quarter pitch up
    assert right.distance(quarter_up)[0] < 0 < left.distance(quarter_up)[0]
    assert left.distance(quarter_up * [1, -1, 1])[0] < 0
    flipped = HelicalRib((0.0, 0.0, 0.0), axis=(0.0, 0.0, -1.0), radius=R, pitch=P, height=H, width=W)
    x = RNG.uniform(-12, 12, size=(500, 3))
    assert np.allclose(flipped.distance(x), right.distance(x), atol=1e-9)
    two = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W, turns=2.0)
    assert two.total_turns == 2.0
    assert HelicalRib((0, 0, 0), radius=R, pitch=P, height=H, width=W, length=12.0).total_turns == 2.0
    inside = np.array([_centre_line(phi) for phi in np.linspace(-1.9 * math.pi, 1.9 * math.pi, 9)])
    assert np.all(two.distance(inside) < 0)
    beyond = np.array([_centre_line(phi) for phi in (-2.5 * math.pi, 2.5 * math.pi)])
    assert np.all(two.distance(beyond) > 0)
    screw = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W, direction="outward")  # on a shaft
    assert screw.distance(_centre_line(1.0, rho=R + H / 2)[None, :])[0] < 0
    assert screw.distance(_centre_line(1.0, rho=R - 0.5)[None, :])[0] == pytest.approx(0.5, abs=1e-12)
    # placed on a tilted axis: the same solid seen in its own frame
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    placed = HelicalRib((1.0, 2.0, 3.0), axis=tuple(axis), radius=R, pitch=P, height=H, width=W, turns=2.0)
    local = RNG.uniform(-12, 12, size=(300, 3))
    world = local @ frame(tuple(axis)).T + np.array([1.0, 2.0, 3.0])
    assert np.allclose(placed.distance(world), two.distance(local), atol=1e-9)


def test_helical_rib_distance_is_nearly_1_lipschitz():
    """|d(x) - d(y)| / |x - y| near the rib (|d| < 3): <= 1.001 for an endless rib, <= 1.1 with cut ends (their
    square cut is first order only; measured 1.0003 and 1.065). The layer depth of walls.py needs no more."""
    x = RNG.uniform(-12, 12, size=(100_000, 3))
    y = x + RNG.normal(scale=0.1, size=x.shape)
    for turns, limit in ((None, 1.001), (2.0, 1.1)):
        rib = HelicalRib((0.0, 0.0, 0.0), radius=R, pitch=P, height=H, width=W, turns=turns)
        dx = rib.distance(x)
        ratio = np.abs(dx - rib.distance(y)) / np.linalg.norm(x - y, axis=1)
        assert ratio[np.abs(dx) < 3].max() < limit, turns


# ------------------------------------------------------------------------------------------ booleans


def test_union_difference_intersection_signs():
    a, b = Box((0.0, 0.0), (4.0, 2.0)), Cylinder((2.0, 0.0), 1.5)
    u, d, i = a | b, a - b, a & b
    assert isinstance(u, Union) and isinstance(d, Difference) and isinstance(i, Intersection)
    pts = np.array([[-1.5, 0.0],  # in a only
                    [3.2, 0.0],  # in b only
                    [1.5, 0.0],  # in both
                    [0.0, 3.0]])  # in neither
    assert list(u.distance(pts) < 0) == [True, True, True, False]
    assert list(d.distance(pts) < 0) == [True, False, False, False]
    assert list(i.distance(pts) < 0) == [False, False, True, False]
    # exact away from the junctions: outside the union is the nearer of the two distances
    far = np.array([[0.0, 3.0], [5.0, 0.0]])
    assert np.allclose(u.distance(far), [2.0, 1.5])
    three = Union(a, b, Plane((0.0, -5.0), (0.0, 1.0)))
    assert three.distance([[0.0, -6.0]])[0] == pytest.approx(-1.0)
    assert Difference(a, b, Cylinder((-2.0, 0.0), 0.5)).distance([[-2.0, 0.0]])[0] > 0
    assert u.dim == d.dim == i.dim == 2


def test_booleans_are_bounds_at_a_buried_seam():
    """Two boxes touching face to face: on the buried seam the union reads 0 though the point is 1 deep."""
    u = Box((-1.0, 0.0), (2.0, 2.0)) | Box((1.0, 0.0), (2.0, 2.0))
    assert u.distance([[0.0, 0.0]])[0] == pytest.approx(0.0)
    assert Box((0.0, 0.0), (4.0, 2.0)).distance([[0.0, 0.0]])[0] == pytest.approx(-1.0)


# ------------------------------------------------------------------------------------------ validation

BAD = [
    (lambda: Cylinder((0, 0, 0), -1.0), "Cylinder.radius"),
    (lambda: Cylinder((0, 0, 0), 1.0, length=0.0), "Cylinder.length"),
    (lambda: Cylinder((0, 0), 1.0, axis=(0, 1)), "Cylinder.axis"),
    (lambda: Cylinder((0, 0), 1.0, length=2.0), "Cylinder.length"),
    (lambda: Cylinder((0, 0, 0), 1.0, axis=(0, 0, 0)), "Cylinder.axis"),
    (lambda: Cylinder((0, 0, math.nan), 1.0), "Cylinder.origin"),
    (lambda: Cylinder((0, 0, 0, 0), 1.0), "Cylinder.origin"),
    (lambda: Box((0, 0), (1.0, 0.0)), "Box.size"),
    (lambda: Box((0, 0), (1.0, 1.0, 1.0)), "Box.size"),
    (lambda: Plane((0, 0, 0), (0, 0)), "Plane.normal"),
    (lambda: Tube((0, 0, 0), 2.0, 1.0), "Tube.outer_radius"),
    (lambda: Tube((0, 0, 0), -1.0, 1.0), "Tube.inner_radius"),
    (lambda: RingRib((0, 0), radius=1.0), "RingRib.origin"),
    (lambda: RingRib((0, 0, 0), radius=1.0, height=1.0), "RingRib.height"),
    (lambda: RingRib((0, 0, 0), radius=1.0, width=-1.0), "RingRib.width"),
    (lambda: RingRib((0, 0, 0), direction="up"), "RingRib.direction"),
    (lambda: HelicalRib((0, 0), radius=1.0), "HelicalRib.origin"),
    (lambda: HelicalRib((0, 0, 0), pitch=0.1, width=0.2), "HelicalRib.width"),
    (lambda: HelicalRib((0, 0, 0), pitch=0.0), "HelicalRib.pitch"),
    (lambda: HelicalRib((0, 0, 0), handedness="up"), "HelicalRib.handedness"),
    (lambda: HelicalRib((0, 0, 0), turns=2.0, length=1.0), "HelicalRib.length"),
    (lambda: HelicalRib((0, 0, 0), turns=-1.0), "HelicalRib.turns"),
    (lambda: HelicalRib((0, 0, 0), radius=1.0, height=1.5), "HelicalRib.height"),
    (lambda: Union(Box((0, 0), (1, 1)), Box((0, 0, 0), (1, 1, 1))), "Union"),
    (lambda: Difference(Box((0, 0), (1, 1))), "Difference"),
    (lambda: Union(), "Union"),
]


@pytest.mark.parametrize("make,name", BAD, ids=[n for _, n in BAD])
def test_bad_parameters_are_refused_naming_the_field(make, name):
    with pytest.raises(ConfigError) as info:
        make()
    msg = str(info.value)
    assert msg.startswith(name) and "\n" not in msg


def test_points_of_the_wrong_shape_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        Cylinder((0, 0, 0), 1.0).distance(np.zeros((4, 2)))
    assert Box((0, 0), (2, 2)).distance([0.0, 0.0]).shape == (1,)


def test_solids_are_frozen_and_hashable():
    c = Cylinder((0, 0, 0), 1.0, axis=(0, 0, 2))
    assert c == Cylinder((0.0, 0.0, 0.0), 1.0, axis=(0.0, 0.0, 1.0))
    assert len({c, Cylinder((0, 0, 0), 1.0, axis=(0, 0, 1))}) == 1
    with pytest.raises(Exception):
        c.radius = 2.0
