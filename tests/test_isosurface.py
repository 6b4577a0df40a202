"""Tests for mps_opt.io.isosurface: Gaussian splat, marching-cubes free surface, VTP/STL/PNG output."""

from __future__ import annotations

import base64
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mps_opt.io.isosurface import (
    DEFAULT_WIDTH,
    iso_surface,
    mesh_area,
    mesh_volume,
    render_png,
    snapshot_surface,
    splat,
    vertex_values,
    write_stl,
    write_vtp,
)

L0 = 0.01  # m: lengths in metres, as a scene would give them
SIGMA = DEFAULT_WIDTH * L0


def _block(nx: int, ny: int, nz: int, l0: float = L0) -> np.ndarray:
    """Simple-cubic block, each particle at the centre of its l0 cell; the cells fill [0, n l0] per axis."""
    axes = [(np.arange(n) + 0.5) * l0 for n in (nx, ny, nz)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _ball(radius_l0: int, l0: float = L0) -> np.ndarray:
    """Lattice points k l0 (k integer) with |k| <= radius_l0."""
    k = np.arange(-radius_l0, radius_l0 + 1)
    pts = np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)
    return pts[(pts**2).sum(axis=1) <= radius_l0**2] * l0


def _surface(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    field, origin, h = splat(positions, L0)
    return iso_surface(field, origin, h)


@pytest.fixture(scope="module")
def cube_mesh() -> tuple[np.ndarray, np.ndarray]:
    return _surface(_block(20, 20, 20))


def _edge_counts(tris: np.ndarray) -> np.ndarray:
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


# --------------------------------------------------------------------------- accuracy


def test_cube_volume_and_area(cube_mesh) -> None:
    """20^3 particles filling a (20 l0)^3 cube: volume within 3 %, area within 5 % of the sharp cube.

    Expected rounding (level 0.5, Gaussian width s = 0.6 l0, side L = 20 l0): the flat faces sit exactly on
    the cells' boundary (test_flat_face_is_at_level_one_half), but along each of the 12 edges the field is
    only Phi(u) Phi(v) of the interior, u, v the depths below the two faces in widths; its 0.5 contour cuts
    the edge at depth 0.545 s on the diagonal. In the continuum limit that misses 0.86 s^2 of cross-section
    and 0.84 s of surface per unit edge length: volume -12 * 0.86 s^2 / L^2 = -0.93 %, area
    -12 * 0.84 s / (6 L) = -5.05 % (corners add O(s^2 / L^2)). The lattice is a little sharper than the
    continuum at an edge (the layer sum exceeds Phi just inside a face), and marching cubes on an l0 / 2
    grid adds a little: measured -0.88 % and -4.82 %. The width 0.6 l0 is the largest that meets the 5 %
    (0.65 l0 measures -5.3 %); the tolerances are the spec's, not widened.
    """
    verts, tris = cube_mesh
    side = 20 * L0
    d_vol = mesh_volume(verts, tris) / side**3 - 1.0
    d_area = mesh_area(verts, tris) / (6 * side**2) - 1.0
    assert abs(d_vol) < 0.03, d_vol
    assert abs(d_area) < 0.05, d_area
    # ... and the error is the edge rounding described above, not something else
    assert d_vol == pytest.approx(-12 * 0.865 * SIGMA**2 / side**2, abs=0.002)
    assert d_area == pytest.approx(-12 * 0.842 * SIGMA / (6 * side), abs=0.005)
    # closed, consistently wound outward: every edge in exactly two triangles, positive volume
    assert set(_edge_counts(tris)) == {2}
    assert verts.min(axis=0) == pytest.approx([0.0] * 3, abs=L0)  # metres, in the particles' frame
    assert verts.max(axis=0) == pytest.approx([side] * 3, abs=L0)


def test_flat_face_is_at_level_one_half() -> None:
    """Half-space lattice: layers at depths (i + 1/2) l0 below the face mirror those above it, so the field at
    the face is half the full-lattice value, 0.5 within the lattice ripple (< 0.5 % at width 0.6 l0)."""
    field, origin, h = splat(_block(20, 20, 20), L0)
    assert h == pytest.approx(L0 / 2)
    i_face = round((0.0 - origin[0]) / h)  # node on the face x = 0
    assert origin[0] + i_face * h == pytest.approx(0.0, abs=1e-12)
    mid = [round((0.1 - o) / h) for o in origin[1:]]  # centre of that face, y = z = 10 l0
    assert field[i_face, mid[0], mid[1]] == pytest.approx(0.5, abs=0.005)
    interior = field[round((0.1 - origin[0]) / h) - 4: round((0.1 - origin[0]) / h) + 4, mid[0], mid[1]]
    np.testing.assert_allclose(interior, 1.0, atol=0.006)  # a filled lattice gives 1 inside


def test_sphere_volume_and_area() -> None:
    """Lattice points within 8 l0 of a lattice point: volume within 3 % of count * l0^3, area within 5 % of
    4 pi r^2 with r from that volume.

    Expected: a ball of radius R blurred by a Gaussian of width s crosses 0.5 at R - s^2 / R, so volume
    -3 s^2 / R^2 = -1.7 % and area -2 s^2 / R^2 = -1.1 %, the latter partly offset by the lattice's terraces
    showing through; measured -1.9 % and +0.65 %.
    """
    pts = _ball(8)
    lattice_volume = len(pts) * L0**3
    r = (3 * lattice_volume / (4 * math.pi)) ** (1 / 3)
    verts, tris = _surface(pts)
    d_vol = mesh_volume(verts, tris) / lattice_volume - 1.0
    d_area = mesh_area(verts, tris) / (4 * math.pi * r**2) - 1.0
    assert abs(d_vol) < 0.03, d_vol
    assert abs(d_area) < 0.05, d_area
    assert set(_edge_counts(tris)) == {2}
    radii = np.linalg.norm(verts, axis=1)
    assert np.all(np.abs(radii - r) < 0.5 * L0)  # round, centred where the particles are


def test_mesh_measures_on_a_tetrahedron() -> None:
    verts = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 4]])
    tris = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # outward
    assert mesh_volume(verts, tris) == pytest.approx(2 * 3 * 4 / 6)
    assert mesh_volume(verts, tris[:, ::-1]) == pytest.approx(-4.0)  # signed
    area = 3 + 4 + 6 + 0.5 * np.linalg.norm(np.cross([-2, 3, 0], [-2, 0, 4]))
    assert mesh_area(verts, tris) == pytest.approx(area)


def test_vertex_values(cube_mesh) -> None:
    """Constant fields come back exactly; a field linear along a face is reproduced on that face (the
    Gaussian average is symmetric along it), away from the edges."""
    verts, _ = cube_mesh
    pts = _block(20, 20, 20)
    speed = vertex_values(verts, pts, np.full(len(pts), 2.5), L0)
    np.testing.assert_allclose(speed, 2.5, rtol=1e-12)
    vel = vertex_values(verts, pts, np.tile([1.0, -2.0, 0.5], (len(pts), 1)), L0)
    assert vel.shape == (len(verts), 3)
    np.testing.assert_allclose(vel, np.tile([1.0, -2.0, 0.5], (len(verts), 1)), rtol=1e-12)
    top = (verts[:, 2] > 0.2 - 0.1 * L0) & np.all((verts[:, :2] > 4 * L0) & (verts[:, :2] < 0.2 - 4 * L0), axis=1)
    assert top.sum() > 100
    x_avg = vertex_values(verts[top], pts, pts[:, 0], L0)
    np.testing.assert_allclose(x_avg, verts[top, 0], atol=0.02 * L0)
    with pytest.raises(ValueError, match="values"):
        vertex_values(verts, pts, np.zeros(3), L0)


# --------------------------------------------------------------------------- files


def _decoded(elem: ET.Element, dtype: str) -> np.ndarray:
    """Independent decoder of one inline-binary DataArray: base64 of [UInt64 byte count][data]."""
    raw = base64.b64decode(elem.text.strip())
    nbytes = int(np.frombuffer(raw[:8], dtype="<u8")[0])
    assert nbytes == len(raw) - 8
    return np.frombuffer(raw[8:], dtype=dtype)


def test_vtp_round_trip(tmp_path: Path) -> None:
    """meshio 5.3 has no .vtp reader, so the file is parsed with xml.etree and decoded here."""
    verts, tris = _surface(_block(4, 5, 6))
    speed = np.linalg.norm(verts, axis=1)
    vel = np.stack([verts[:, 0], -verts[:, 1], 2 * verts[:, 2]], axis=1)
    out = tmp_path / "surf.vtp"
    write_vtp(out, verts, tris, {"speed": speed, "velocity": vel})

    root = ET.parse(out).getroot()
    assert root.get("type") == "PolyData" and root.get("header_type") == "UInt64"
    assert root.get("byte_order") == "LittleEndian"
    piece = root.find("PolyData/Piece")
    assert int(piece.get("NumberOfPoints")) == len(verts)
    assert int(piece.get("NumberOfPolys")) == len(tris)
    pts = piece.find("Points/DataArray")
    assert pts.get("type") == "Float64" and pts.get("NumberOfComponents") == "3"
    np.testing.assert_array_equal(_decoded(pts, "<f8").reshape(-1, 3), verts)
    polys = {e.get("Name"): e for e in piece.findall("Polys/DataArray")}
    np.testing.assert_array_equal(_decoded(polys["connectivity"], "<i8").reshape(-1, 3), tris)
    np.testing.assert_array_equal(_decoded(polys["offsets"], "<i8"), 3 * np.arange(1, len(tris) + 1))
    pdata = {e.get("Name"): e for e in piece.findall("PointData/DataArray")}
    assert set(pdata) == {"speed", "velocity"}
    np.testing.assert_array_equal(_decoded(pdata["speed"], "<f8"), speed)
    assert pdata["velocity"].get("NumberOfComponents") == "3"
    np.testing.assert_array_equal(_decoded(pdata["velocity"], "<f8").reshape(-1, 3), vel)
    assert not list(tmp_path.glob(".*tmp*"))  # atomic write left no temporary behind

    with pytest.raises(ValueError, match="speed"):
        write_vtp(tmp_path / "bad.vtp", verts, tris, {"speed": speed[:-1]})


def test_stl_round_trip(tmp_path: Path, cube_mesh) -> None:
    from stl import mesh

    verts, tris = cube_mesh
    out = tmp_path / "surf.stl"
    write_stl(out, verts, tris)
    back = mesh.Mesh.from_file(str(out))
    assert len(back.vectors) == len(tris)
    volume, _cog, _inertia = back.get_mass_properties()
    assert volume == pytest.approx(mesh_volume(verts, tris), rel=1e-5)  # STL stores float32
    assert float(back.areas.sum()) == pytest.approx(mesh_area(verts, tris), rel=1e-5)


def test_png_written(tmp_path: Path) -> None:
    from matplotlib.image import imread

    verts, tris = _surface(_block(6, 4, 3))
    out = tmp_path / "surf.png"
    render_png(out, verts, tris, verts[:, 2], label="height", units="m", title="block", figsize=(4, 3), dpi=50)
    assert out.stat().st_size > 1000
    img = imread(out)
    assert img.shape == (150, 200, 4)
    assert np.ptp(img[..., :3]) > 0.5  # something drawn, not a blank canvas


def test_snapshot_surface(tmp_path: Path) -> None:
    """Walls excluded by is_fluid; files written; point data speed is |u|; numbers agree with the files."""
    from stl import mesh

    fluid = _block(8, 8, 8)
    wall = _block(10, 10, 2) - np.array([L0, L0, 2 * L0])  # two layers below the fluid
    pos = np.concatenate([fluid, wall])
    vel = np.tile([0.0, 0.6, 0.8], (len(pos), 1))
    vel[len(fluid):] = 0.0
    is_fluid = np.arange(len(pos)) < len(fluid)
    res = snapshot_surface(tmp_path / "surf", "t0001", pos, vel, is_fluid, L0)

    for key in ("vtp", "stl", "png"):
        assert Path(res[key]).is_file() and Path(res[key]).stat().st_size > 0
        assert Path(res[key]).name == f"t0001.{key}"
    assert res["width_m"] == pytest.approx(SIGMA) and res["spacing_m"] == pytest.approx(L0 / 2)
    assert res["level"] == 0.5
    alone = _surface(fluid)
    assert res["volume_m3"] == pytest.approx(mesh_volume(*alone), rel=1e-12)  # the walls are left out
    assert res["area_m2"] == pytest.approx(mesh_area(*alone), rel=1e-12)
    assert res["n_triangles"] == len(alone[1])
    back = mesh.Mesh.from_file(res["stl"])
    assert back.get_mass_properties()[0] == pytest.approx(res["volume_m3"], rel=1e-5)
    piece = ET.parse(res["vtp"]).getroot().find("PolyData/Piece")
    speed = {e.get("Name"): e for e in piece.findall("PointData/DataArray")}["speed"]
    np.testing.assert_allclose(_decoded(speed, "<f8"), 1.0, rtol=1e-12)
    assert len(_decoded(speed, "<f8")) == res["n_vertices"]


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"positions": np.zeros((5, 2))}, r"positions: expected shape \(N, 3\)"),
        ({"positions": np.zeros((0, 3))}, r"positions: .*N >= 1"),
        ({"positions": np.full((5, 3), np.nan)}, "positions: .*finite"),
        ({"l0": 0.0}, r"l0: must be a finite number > 0 \(m\)"),
        ({"l0": -0.01}, r"l0: must be a finite number > 0"),
        ({"l0": float("nan")}, r"l0: must be a finite number > 0"),
        ({"is_fluid": np.zeros(27, dtype=bool)}, r"is_fluid: no fluid particles \(need at least 1 True"),
        ({"is_fluid": np.ones(27)}, "is_fluid: expected a bool array"),
        ({"velocity": np.zeros((27, 2))}, r"velocity: expected shape \(27, 3\)"),
        ({"width": 0.0}, r"width: must be a finite number > 0"),
        ({"spacing": -1.0}, r"spacing: must be a finite number > 0"),
        ({"level": 1.0}, r"level: must lie in \(0, 1\)"),
        ({"stem": "a/b"}, "stem: "),
    ],
)
def test_bad_input(tmp_path: Path, kwargs: dict, match: str) -> None:
    args = {
        "out_dir": tmp_path,
        "stem": "s",
        "positions": _block(3, 3, 3),
        "velocity": np.zeros((27, 3)),
        "is_fluid": np.ones(27, dtype=bool),
        "l0": L0,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        snapshot_surface(**args)
    assert not list(tmp_path.iterdir())  # nothing written


def test_bad_input_to_the_pieces() -> None:
    with pytest.raises(ValueError, match=r"positions: expected shape \(N, 3\)"):
        splat(np.zeros((4, 2)), L0)
    with pytest.raises(ValueError, match="l0: must be a finite number > 0"):
        splat(np.zeros((4, 3)), -1.0)
    field, origin, h = splat(_block(2, 2, 2), L0)
    with pytest.raises(ValueError, match=r"level: must lie strictly inside the field range"):
        iso_surface(field, origin, h, level=2.0)
    with pytest.raises(ValueError, match="field: expected a 3D array"):
        iso_surface(field[0], origin, h)
    with pytest.raises(ValueError, match=r"tris: indices must lie in \[0, 2\]"):
        mesh_volume(np.zeros((3, 3)), np.array([[0, 1, 3]]))
