"""STL import (mps_opt.geometry.stl): meshed cube and cylinder written to STL (binary and ASCII) against their
analytic distances; open, non-manifold and misoriented meshes refused with one line; mesh -> particles."""
import math

import numpy as np
import pytest

from mps_opt.geometry import Box, Cylinder, Plane, scene_particles, wall_particles
from mps_opt.geometry.stl import MeshError, MeshSolid, TriangleMesh, load_stl, read_stl
from mps_opt.kernel.neighbours import build_neighbour_list
from mps_opt.kernel.operators import number_density
from mps_opt.kernel.particles import FLUID
from mps_opt.kernel.weights import lattice_constants

RNG = np.random.default_rng(3)


def cube_triangles(lo, hi) -> np.ndarray:
    """(12, 3, 3) outward-wound triangles of the box lo..hi."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                  for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]  # -z +z -y +y -x +x
    tris = []
    for a, b, cc, d in quads:
        tris += [(a, b, cc), (a, cc, d)]
    return c[np.array(tris)]


def cylinder_triangles(radius, z0, z1, n=96) -> np.ndarray:
    """Closed polygonal prism of n sides round the z axis, outward-wound, caps fanned from their centres."""
    t = 2 * math.pi * np.arange(n) / n
    ring = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
    nxt = np.roll(ring, -1, axis=0)

    def at(xy, z):
        return np.column_stack([xy, np.full(len(xy), z)])

    b0, b1, t0, t1 = at(ring, z0), at(nxt, z0), at(ring, z1), at(nxt, z1)
    cb, ct = np.tile([0.0, 0.0, z0], (n, 1)), np.tile([0.0, 0.0, z1], (n, 1))
    side = np.concatenate([np.stack([b0, b1, t1], 1), np.stack([b0, t1, t0], 1)])
    caps = np.concatenate([np.stack([cb, b1, b0], 1), np.stack([ct, t0, t1], 1)])
    return np.concatenate([side, caps])


def tube_triangles(r_in, r_out, z0, z1, n=64) -> np.ndarray:
    """Closed thick-walled tube (not convex: a concave bore), outward-wound."""
    t = 2 * math.pi * np.arange(n) / n
    u = np.stack([np.cos(t), np.sin(t)], axis=1)
    un = np.roll(u, -1, axis=0)

    def at(xy, z):
        return np.column_stack([xy, np.full(len(xy), z)])

    o0, o1, O0, O1 = at(r_out * u, z0), at(r_out * un, z0), at(r_out * u, z1), at(r_out * un, z1)
    i0, i1, I0, I1 = at(r_in * u, z0), at(r_in * un, z0), at(r_in * u, z1), at(r_in * un, z1)
    quads = [(o0, o1, O1, O0), (i1, i0, I0, I1), (i0, i1, o1, o0), (O0, O1, I1, I0)]  # outside, bore, bottom, top
    return np.concatenate([np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]) for a, b, c, d in quads])


def write_binary(path, triangles):
    from stl import Mode
    from stl import mesh as stl_mesh

    m = stl_mesh.Mesh(np.zeros(len(triangles), dtype=stl_mesh.Mesh.dtype))
    m.vectors[:] = triangles
    m.save(str(path), mode=Mode.BINARY)
    return path


def write_ascii(path, triangles):
    lines = ["solid test"]
    for tri in triangles:
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        n = n / (np.linalg.norm(n) or 1.0)
        lines += [f"  facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}", "    outer loop"]
        lines += [f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}" for v in tri]
        lines += ["    endloop", "  endfacet"]
    path.write_text("\n".join(lines + ["endsolid test", ""]))
    return path


LO, HI = (-0.75, -0.5, 0.25), (0.75, 1.0, 1.5)  # dyadic: exact in the file's float32


@pytest.mark.parametrize("writer", [write_binary, write_ascii])
def test_meshed_cube_matches_the_analytic_box(tmp_path, writer):
    path = writer(tmp_path / "cube.stl", cube_triangles(LO, HI))
    solid = load_stl(path)
    box = Box(tuple((np.add(LO, HI)) / 2), tuple(np.subtract(HI, LO)))
    far = RNG.uniform(-2.5, 2.5, size=(3000, 3))
    near = RNG.uniform(LO, HI, size=(1000, 3))
    axis = RNG.integers(0, 3, 1000)
    face = np.where(RNG.random(1000) < 0.5, np.asarray(LO)[axis], np.asarray(HI)[axis])
    near[np.arange(1000), axis] = face + RNG.normal(scale=0.05, size=1000)  # close to a face, both sides
    x = np.concatenate([far, near])
    assert np.allclose(solid.distance(x), box.distance(x), atol=1e-9)
    w = solid.winding_number(x)
    inside = box.distance(x) < -1e-6
    outside = box.distance(x) > 1e-6
    assert np.allclose(w[inside], 1.0, atol=1e-9) and np.allclose(w[outside], 0.0, atol=1e-9)


def test_meshed_cylinder_matches_the_analytic_cylinder(tmp_path):
    """A 96-sided prism: distances within its sagitta R (1 - cos(pi/96)) of the round cylinder's."""
    r, z0, z1 = 0.5, -0.25, 0.75
    solid = load_stl(write_binary(tmp_path / "cyl.stl", cylinder_triangles(r, z0, z1)))
    cyl = Cylinder((0.0, 0.0, (z0 + z1) / 2), r, length=z1 - z0)
    sagitta = r * (1 - math.cos(math.pi / 96))
    x = RNG.uniform(-1.0, 1.2, size=(4000, 3))
    d_mesh, d_cyl = solid.distance(x), cyl.distance(x)
    assert np.abs(d_mesh - d_cyl).max() <= sagitta + 1e-6
    clear = np.abs(d_cyl) > sagitta + 1e-6
    assert np.array_equal(d_mesh[clear] < 0, d_cyl[clear] < 0)
    # from the centre: the inscribed polygon's apothem; above the cap: the height over it
    assert solid.distance([[0.0, 0.0, 0.25]])[0] == pytest.approx(-r * math.cos(math.pi / 96), abs=1e-7)
    assert solid.distance([[0.0, 0.0, 1.75]])[0] == pytest.approx(1.0, abs=1e-7)


def test_meshed_tube_sign_agrees_with_the_winding_number_and_pruning_is_exact(tmp_path):
    """A non-convex mesh (a tube with a concave bore): the pseudonormal sign equals the generalized winding
    number's everywhere off the surface, the pruned distance equals the all-triangles one, and both follow the
    analytic tube within the polygon's sagitta."""
    from mps_opt.geometry import Tube
    from mps_opt.geometry.stl import _closest

    r_in, r_out, z0, z1, n = 0.3, 0.5, 0.0, 0.4, 64
    solid = load_stl(write_binary(tmp_path / "tube.stl", tube_triangles(r_in, r_out, z0, z1, n)))
    x = np.concatenate([RNG.uniform(-0.7, 0.7, size=(3000, 3)),
                        np.column_stack([RNG.uniform(-0.52, 0.52, (2000, 2)), RNG.uniform(-0.02, 0.42, 2000)])])
    d = solid.distance(x)
    w = solid.winding_number(x)
    off = np.abs(d) > 1e-9
    assert np.array_equal(d[off] < 0, w[off] > 0.5)
    assert np.allclose(w[off], np.round(w[off]), atol=1e-6)
    brute = np.sqrt(_closest(x - solid._tri["centre"], solid._tri)[0].min(axis=1))
    assert np.allclose(np.abs(d), brute, rtol=0, atol=1e-12)
    tube = Tube((0.0, 0.0, (z0 + z1) / 2), r_in, r_out, length=z1 - z0)
    assert np.abs(d - tube.distance(x)).max() <= r_out * (1 - math.cos(math.pi / n)) + 1e-7  # float32 corners


def test_an_inside_out_mesh_gives_the_same_distance(tmp_path):
    tris = cube_triangles(LO, HI)[:, ::-1, :]
    solid = load_stl(write_binary(tmp_path / "flipped.stl", tris))
    x = RNG.uniform(-2, 2, size=(500, 3))
    box = Box(tuple((np.add(LO, HI)) / 2), tuple(np.subtract(HI, LO)))
    assert np.allclose(solid.distance(x), box.distance(x), atol=1e-9)
    assert solid.mesh.signed_volume() == pytest.approx(-1.5 * 1.5 * 1.25)


BROKEN = {
    "open": (lambda t: t[1:], "3 open edges"),
    "non_manifold": (lambda t: np.concatenate([t, t[:1]]), "3 non-manifold edges"),
    "misoriented": (lambda t: np.concatenate([t[:1, ::-1], t[1:]]), "3 edges whose two triangles run the same way"),
    "degenerate": (lambda t: np.concatenate([t, np.stack([t[0, 0], t[0, 0], t[0, 1]])[None]]),
                   "degenerate triangles"),
}


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_open_or_non_manifold_mesh_is_refused_with_one_line(tmp_path, kind):
    """One triangle removed (open), one doubled (non-manifold), one flipped, one degenerate: refused, the
    message one line naming the problem and the count."""
    change, words = BROKEN[kind]
    path = write_binary(tmp_path / f"{kind}.stl", change(cube_triangles(LO, HI)))
    with pytest.raises(MeshError) as info:
        load_stl(path)
    msg = str(info.value)
    assert "\n" not in msg and words in msg and "not a closed manifold mesh" in msg and str(path) in msg


def test_counts_of_bad_edges():
    tris = cylinder_triangles(0.5, 0.0, 1.0, n=16)
    mesh = TriangleMesh.from_triangles(tris)
    assert mesh.edge_problems() == {"open": 0, "non_manifold": 0, "misoriented": 0, "degenerate": 0}
    assert TriangleMesh.from_triangles(np.delete(tris, [0, 16], axis=0)).edge_problems()["open"] == 4  # one quad
    assert TriangleMesh.from_triangles(tris[2:]).edge_problems()["open"] == 6  # two triangles apart
    assert mesh.vertices.shape == (2 * 16 + 2, 3)  # welded


def test_unreadable_or_empty_file_is_refused(tmp_path):
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 not an stl")
    with pytest.raises(MeshError) as info:
        read_stl(junk)
    assert "\n" not in str(info.value) and str(junk) in str(info.value)
    with pytest.raises(MeshError):
        read_stl(tmp_path / "missing.stl")


def test_mesh_solid_gives_the_same_particles_as_the_analytic_box(tmp_path):
    """Closed mesh -> signed distance -> particles: the meshed cube's walls, dummies and fluid are the
    analytic box's, point for point and type for type (faces on lattice planes of l0 = 0.125 m)."""
    l0 = 0.125
    solid = load_stl(write_binary(tmp_path / "cube.stl", cube_triangles(LO, HI)))
    box = Box(tuple((np.add(LO, HI)) / 2), tuple(np.subtract(HI, LO)))
    bounds = ((-1.5, -1.5, -0.5), (1.5, 1.75, 2.0))
    p_mesh, t_mesh = wall_particles(solid, l0, bounds, re_max=2.1)
    p_box, t_box = wall_particles(box, l0, bounds, re_max=2.1)
    assert np.array_equal(p_mesh, p_box) and np.array_equal(t_mesh, t_box)
    # a fluid around the meshed block standing on a floor: full number density next to it
    pos, ptype = scene_particles(solid | Plane((0.0, 0.0, 0.25), (0.0, 0.0, 1.0)), l0, bounds, re_max=3.1)
    assert len(np.unique(pos, axis=0)) == len(pos)
    ns, ni = build_neighbour_list(pos, 2.1 * l0)
    n = number_density(pos, ns, ni, 2.1 * l0)
    lo, hi = np.asarray(bounds[0]), np.asarray(bounds[1])
    sel = (ptype == FLUID) & (box.distance(pos) < 2 * l0) & np.all((pos > lo + 0.3) & (pos < hi - 0.3), axis=1)
    assert sel.sum() > 50
    assert np.allclose(n[sel], lattice_constants(2.1, 3, l0).n0, rtol=1e-12)


def test_points_of_the_wrong_shape_are_refused():
    solid = MeshSolid(TriangleMesh.from_triangles(cube_triangles(LO, HI)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        solid.distance(np.zeros((3, 2)))
    with pytest.raises(MeshError, match="shape"):
        TriangleMesh.from_triangles(np.zeros((4, 3)))


def test_chunking_does_not_change_the_answer():
    tris = cylinder_triangles(0.5, 0.0, 1.0, n=32)
    x = RNG.uniform(-1, 1.5, size=(700, 3))
    a = MeshSolid(TriangleMesh.from_triangles(tris)).distance(x)
    b = MeshSolid(TriangleMesh.from_triangles(tris), chunk=200).distance(x)
    assert np.allclose(a, b, rtol=0, atol=1e-12)  # only the matrix products' rounding differs
