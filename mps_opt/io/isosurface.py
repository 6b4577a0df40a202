"""Free-surface meshes of 3D particle snapshots without ParaView: splat, marching cubes, VTP/STL/PNG.

Fluid particles are splatted onto a regular grid with a Gaussian kernel, so that a filled lattice of
spacing l0 gives a "fluid fraction" field of 1 inside and 0 outside; the level-0.5 iso-surface of that field
(scikit-image marching cubes) is the free surface. Lengths are metres throughout. Method, accuracy and cost:
docs/isosurface.md.
"""

from __future__ import annotations

import io
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Union

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from .atomic import write_atomic
from .vtk import _as_field, _data_array, _serialize

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "DEFAULT_WIDTH",
    "DEFAULT_SPACING",
    "DEFAULT_LEVEL",
    "splat",
    "iso_surface",
    "vertex_values",
    "mesh_volume",
    "mesh_area",
    "write_vtp",
    "write_stl",
    "render_png",
    "snapshot_surface",
]

DEFAULT_WIDTH = 0.6
"""Gaussian standard deviation, in units of l0: the largest width that keeps a 20 l0 cube within 5 % in area.

A wider kernel smooths particle disorder better, but the 0.5 level rounds every right-angled edge: in the
continuum limit the rounded profile misses 0.86 width^2 of cross-section and 0.84 width of surface per unit
edge length, and a sphere of radius R shrinks by width^2 / R. For a cube of side L that is 1.68 width / L of
its area (5.1 % at 0.6 l0 and L = 20 l0, 4.8 % measured on the lattice; 0.65 l0 measures 5.3 %). At 0.6 l0
the field of a filled lattice is 1 within 0.5 % (the lattice ripple exp(-2 pi^2 width^2 / l0^2) per axis)."""

DEFAULT_SPACING = 0.5
"""Grid spacing, in units of l0: two nodes per particle spacing. Halving it moves the 20 l0 cube's volume and
area by 0.1 % and 0.3 % only, so the default is not what limits the accuracy."""

DEFAULT_LEVEL = 0.5
"""Iso-level of the fluid-fraction field. At a flat face of a half-space lattice, the particle layers on either
side of the cell boundary are mirror images, so the field there is exactly half its interior value: 0.5 puts
the surface on the boundary of the particles' cells and conserves volume for flat faces."""

_CUTOFF = 4.0
"""Splat kernel support, in widths, per axis (the Gaussian is 3e-4 of its peak there, so truncation leaves no
visible lattice ripple; at 3 widths it is 1 %). The grid is padded by this plus one node: the whole stencil
fits, and the field is 0 on the grid boundary, so the surface is closed."""

_MAX_NODES = 100_000_000
"""Largest grid splat builds (0.8 GB of float64); beyond it, a larger spacing is asked for."""


# --------------------------------------------------------------------------- validation


def _positions(positions: ArrayLike, name: str = "positions") -> np.ndarray:
    """(N, 3) finite float64 positions with N >= 1, or ValueError naming `name`."""
    pos = np.asarray(positions)
    if pos.dtype.kind not in "biuf":
        raise ValueError(f"{name}: expected a numeric array of shape (N, 3), got dtype {pos.dtype}")
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (N, 3) with N >= 1 (3D positions in m), got {pos.shape}")
    pos = pos.astype(np.float64, copy=False)
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"{name}: all coordinates must be finite (m)")
    return pos


def _positive(value: object, name: str, unit: str) -> float:
    """A finite float > 0, or ValueError naming `name` and the allowed range."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a finite number > 0 ({unit}), got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0 ({unit}), got {value!r}")
    return x


def _scales(l0: float, width: float | None, spacing: float | None) -> tuple[float, float, float]:
    """(l0, width, spacing) in m; width and spacing default to DEFAULT_WIDTH and DEFAULT_SPACING times l0."""
    l0 = _positive(l0, "l0", "m")
    sigma = DEFAULT_WIDTH * l0 if width is None else _positive(width, "width", "m")
    h = DEFAULT_SPACING * l0 if spacing is None else _positive(spacing, "spacing", "m")
    return l0, sigma, h


def _tris(verts: ArrayLike, tris: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) float64 vertices and (K, 3) int64 triangles indexing them, or ValueError."""
    v = np.asarray(verts, dtype=np.float64)
    t = np.asarray(tris)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"verts: expected shape (M, 3) in m, got {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and t.dtype.kind not in "iu"):
        raise ValueError(f"tris: expected integer shape (K, 3), got {t.shape} {t.dtype}")
    t = t.astype(np.int64, copy=False)
    if t.size and (t.min() < 0 or t.max() >= v.shape[0]):
        raise ValueError(f"tris: indices must lie in [0, {v.shape[0] - 1}] (M = {v.shape[0]} vertices)")
    return v, t


# --------------------------------------------------------------------------- splatting


@nb.njit(cache=True)
def _splat_kernel(pos, weight, origin, h, sigma, cutoff, out):  # pragma: no cover - compiled
    """out[i, j, k] += weight[p] * w(x_i - x_p) w(y_j - y_p) w(z_k - z_p) for every particle p, w the 1D
    Gaussian of std sigma truncated at |d| <= cutoff and renormalised to unit integral. Nodes outside `out`
    are skipped (the caller pads the grid so that none is needed)."""
    norm1 = 1.0 / (math.sqrt(2.0 * math.pi) * sigma * math.erf(cutoff / (math.sqrt(2.0) * sigma)))
    inv = 0.5 / (sigma * sigma)
    m = int(math.ceil(cutoff / h)) + 1
    w = np.zeros((3, 2 * m + 1))
    lo = np.zeros(3, dtype=np.int64)
    cnt = np.zeros(3, dtype=np.int64)
    for p in range(pos.shape[0]):
        for a in range(3):
            c = (pos[p, a] - origin[a]) / h
            first = max(int(math.ceil(c - cutoff / h)), 0)
            last = min(int(math.floor(c + cutoff / h)), out.shape[a] - 1, first + 2 * m)
            lo[a] = first
            cnt[a] = max(last - first + 1, 0)
            for s in range(cnt[a]):
                d = (first + s) * h + origin[a] - pos[p, a]
                w[a, s] = norm1 * math.exp(-d * d * inv)
        wp = weight[p]
        for si in range(cnt[0]):
            wi = wp * w[0, si]
            i = lo[0] + si
            for sj in range(cnt[1]):
                wij = wi * w[1, sj]
                j = lo[1] + sj
                for sk in range(cnt[2]):
                    out[i, j, lo[2] + sk] += wij * w[2, sk]


def splat(
    positions: ArrayLike,
    l0: float,
    *,
    width: float | None = None,
    spacing: float | None = None,
    weights: ArrayLike | None = None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Fluid-fraction field of particles at `positions` (N, 3) m: field = sum_i l0^3 W(|x - x_i|).

    Each particle carries the volume l0^3 (m^3) and W is a normalised 3D Gaussian (1/m^3) of std `width`
    (m, default DEFAULT_WIDTH * l0, chosen for accuracy: see there), truncated at 4 widths per axis and
    renormalised, so a filled lattice of spacing l0 gives 1 inside. The grid has spacing `spacing` (m,
    default l0 / 2) and is padded by 4 widths plus one node round the particles, so the field is 0 on its
    boundary. `weights` (N,),
    optional, multiply each particle's volume (e.g. a particle value, for a weighted average).
    Returns (field (nx, ny, nz), origin (3,) m of node [0, 0, 0], spacing m); node [i, j, k] sits at
    origin + spacing * (i, j, k).
    """
    pos = _positions(positions)
    l0, sigma, h = _scales(l0, width, spacing)
    w = np.full(pos.shape[0], l0**3)
    if weights is not None:
        wt = np.asarray(weights, dtype=np.float64)
        if wt.shape != (pos.shape[0],) or not np.all(np.isfinite(wt)):
            raise ValueError(f"weights: expected {pos.shape[0]} finite values, got shape {wt.shape}")
        w = w * wt
    cutoff = _CUTOFF * sigma
    pad = h * (math.ceil(cutoff / h) + 1)
    origin = pos.min(axis=0) - pad
    shape = tuple(int(s) for s in np.ceil((pos.max(axis=0) - origin + pad) / h).astype(np.int64) + 1)
    if math.prod(shape) > _MAX_NODES:
        raise ValueError(
            f"spacing: {h:g} m gives a grid of {shape} nodes, above {_MAX_NODES}; use a larger spacing"
        )
    field = np.zeros(shape)
    _splat_kernel(pos, w, origin, h, sigma, cutoff, field)
    return field, origin, h


# --------------------------------------------------------------------------- iso-surface


def iso_surface(
    field: ArrayLike, origin: ArrayLike, spacing: float, level: float = DEFAULT_LEVEL
) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle mesh of {field = level} by marching cubes (Lewiner, scikit-image).

    `field` (nx, ny, nz) on nodes origin + spacing * (i, j, k) (origin (3,) m, spacing m), e.g. from splat.
    Returns vertices (M, 3) in m and triangles (K, 3) int64, wound so that normals point outward (towards
    lower field), which makes mesh_volume positive.
    """
    from skimage.measure import marching_cubes

    f = np.asarray(field, dtype=np.float64)
    if f.ndim != 3 or min(f.shape) < 2:
        raise ValueError(f"field: expected a 3D array with at least 2 nodes per axis, got shape {f.shape}")
    o = np.asarray(origin, dtype=np.float64)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise ValueError(f"origin: expected 3 finite coordinates (m), got {origin!r}")
    h = _positive(spacing, "spacing", "m")
    lo, hi = float(f.min()), float(f.max())
    lev = float(level)
    if not (lo < lev < hi):
        raise ValueError(f"level: must lie strictly inside the field range ({lo:g}, {hi:g}), got {level!r}")
    verts, faces, _normals, _values = marching_cubes(f, lev, spacing=(h, h, h))
    # skimage winds faces so (v1 - v0) x (v2 - v0) points up the gradient (into the fluid); flip to outward.
    tris = faces[:, ::-1].astype(np.int64)
    return verts.astype(np.float64) + o, np.ascontiguousarray(tris)


def vertex_values(
    verts: ArrayLike,
    positions: ArrayLike,
    values: ArrayLike,
    l0: float,
    *,
    width: float | None = None,
) -> np.ndarray:
    """Particle values (N,) or (N, k), any unit, averaged onto mesh vertices (M, 3) m with the splat kernel.

    Each vertex gets sum_i v_i W(x - x_i) / sum_i W(x - x_i) over particles within 3 widths (W the Gaussian
    of std `width`, default DEFAULT_WIDTH * l0, as in splat), so a vertex shows what the fluid just inside it
    carries. A vertex with no particle within 3 widths gets NaN. Returns (M,) or (M, k) in the unit of
    `values`.
    """
    from scipy.spatial import cKDTree

    v = np.asarray(verts, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"verts: expected shape (M, 3) in m, got {v.shape}")
    pos = _positions(positions)
    val = np.asarray(values, dtype=np.float64)
    if val.ndim not in (1, 2) or val.shape[0] != pos.shape[0]:
        raise ValueError(f"values: expected shape ({pos.shape[0]},) or ({pos.shape[0]}, k), got {val.shape}")
    _l0, sigma, _h = _scales(l0, width, None)
    flat = val.reshape(pos.shape[0], -1)
    out = np.full((v.shape[0], flat.shape[1]), np.nan)
    if v.shape[0]:
        pairs = cKDTree(v).sparse_distance_matrix(cKDTree(pos), 3.0 * sigma, output_type="ndarray")
        i, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
        w = np.exp(-0.5 * (pairs["v"] / sigma) ** 2)
        den = np.bincount(i, weights=w, minlength=v.shape[0])
        num = np.stack([np.bincount(i, weights=w * flat[j, c], minlength=v.shape[0])
                        for c in range(flat.shape[1])], axis=1)
        ok = den > 0
        out[ok] = num[ok] / den[ok, None]
    return out[:, 0] if val.ndim == 1 else out


# --------------------------------------------------------------------------- mesh measures


def mesh_volume(verts: ArrayLike, tris: ArrayLike) -> float:
    """Enclosed volume (m^3) by the divergence theorem: sum over triangles of v0 . (v1 x v2) / 6.

    Signed: positive for a closed mesh wound outward (as iso_surface returns it), negative if wound inward.
    """
    v, t = _tris(verts, tris)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def mesh_area(verts: ArrayLike, tris: ArrayLike) -> float:
    """Total triangle area (m^2): sum of |(v1 - v0) x (v2 - v0)| / 2."""
    v, t = _tris(verts, tris)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2.0)


# --------------------------------------------------------------------------- writers


def write_vtp(path: PathLike, verts: ArrayLike, tris: ArrayLike, point_data: Mapping[str, ArrayLike] | None = None) -> None:
    """Write a triangle mesh as VTK XML PolyData (.vtp) with per-vertex fields, for ParaView.

    Same encoding as mps_opt.io.vtk (inline binary, base64, UInt64 header, little-endian); points in m
    (Float64), triangles as Polys (Int64 connectivity and offsets). Written atomically.
    """
    v, t = _tris(verts, tris)
    fields = [_as_field(k, val, v.shape[0]) for k, val in (point_data or {}).items()]
    root = ET.Element(
        "VTKFile", type="PolyData", version="1.0", byte_order="LittleEndian", header_type="UInt64"
    )
    piece = ET.SubElement(
        ET.SubElement(root, "PolyData"),
        "Piece",
        NumberOfPoints=str(v.shape[0]),
        NumberOfVerts="0",
        NumberOfLines="0",
        NumberOfStrips="0",
        NumberOfPolys=str(t.shape[0]),
    )
    pdata = ET.SubElement(piece, "PointData")
    for name, values in fields:
        _data_array(pdata, name, values)
    ET.SubElement(piece, "CellData")
    _data_array(ET.SubElement(piece, "Points"), "Points", v)
    polys = ET.SubElement(piece, "Polys")
    _data_array(polys, "connectivity", t.reshape(-1))
    _data_array(polys, "offsets", 3 * np.arange(1, t.shape[0] + 1, dtype=np.int64))
    write_atomic(path, _serialize(root))


def write_stl(path: PathLike, verts: ArrayLike, tris: ArrayLike) -> None:
    """Write a triangle mesh as binary STL (coordinates in m, float32 as STL stores them), atomically.

    For CAD tools and independent readers (numpy-stl); normals are recomputed from the winding.
    """
    from stl import Mode, mesh

    v, t = _tris(verts, tris)
    data = np.zeros(t.shape[0], dtype=mesh.Mesh.dtype)
    data["vectors"] = v[t]
    buf = io.BytesIO()
    mesh.Mesh(data).save(Path(path).name, fh=buf, mode=Mode.BINARY)
    write_atomic(path, buf.getvalue())


def render_png(
    path: PathLike,
    verts: ArrayLike,
    tris: ArrayLike,
    values: ArrayLike,
    *,
    label: str = "speed",
    units: str = "m/s",
    title: str | None = None,
    cmap: str = "viridis",
    figsize: tuple[float, float] = (6.4, 4.8),
    dpi: int = 100,
    elev: float = 25.0,
    azim: float = -60.0,
    shade: bool = True,
) -> None:
    """Render the mesh to a PNG of figsize * dpi pixels, faces coloured by the mean of their vertices' `values`.

    Headless (a bare matplotlib Figure on the Agg canvas, no pyplot state), equal scale on x, y and z (m),
    colour bar labelled "label [units]", view from elevation `elev` and azimuth `azim` (degrees). `shade`
    darkens faces turned away from the light so the shape reads; the colour bar gives the unshaded colours.
    Written atomically.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    v, t = _tris(verts, tris)
    vals = np.asarray(values, dtype=np.float64)
    if vals.shape != (v.shape[0],):
        raise ValueError(f"values: expected shape ({v.shape[0]},), one per vertex, got {vals.shape}")
    if t.shape[0] == 0:
        raise ValueError("tris: no triangles to render (K = 0)")
    face = np.nanmean(vals[t], axis=1) if np.isnan(vals).any() else vals[t].mean(axis=1)
    finite = face[np.isfinite(face)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    norm = Normalize(vmin=lo, vmax=hi)
    sm = ScalarMappable(norm=norm, cmap=cmap)

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    colours = sm.to_rgba(face)
    ax.add_collection3d(
        Poly3DCollection(v[t], facecolors=colours, edgecolors=colours, linewidths=0.2, shade=shade)
    )
    vmin, vmax = v.min(axis=0), v.max(axis=0)
    ext = np.maximum(vmax - vmin, 1e-12 * max(float(np.abs(v).max()), 1.0))
    ax.set_xlim(vmin[0], vmin[0] + ext[0])
    ax.set_ylim(vmin[1], vmin[1] + ext[1])
    ax.set_zlim(vmin[2], vmin[2] + ext[2])
    ax.set_box_aspect(tuple(ext))  # equal scale on the three axes
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=elev, azim=azim)
    if title:
        ax.set_title(title)
    fig.colorbar(sm, ax=ax, shrink=0.7, pad=0.12, label=f"{label} [{units}]")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_atomic(path, buf.getvalue())


# --------------------------------------------------------------------------- convenience


def snapshot_surface(
    out_dir: PathLike,
    stem: str,
    positions: ArrayLike,
    velocity: ArrayLike,
    is_fluid: ArrayLike,
    l0: float,
    *,
    width: float | None = None,
    spacing: float | None = None,
    level: float = DEFAULT_LEVEL,
    png: bool = True,
    title: str | None = None,
) -> dict:
    """Free surface of one 3D snapshot: splat the fluid particles, mesh the `level` iso-surface, write
    out_dir/stem.vtp (point data speed m/s and velocity m/s), stem.stl and, if `png`, stem.png.

    positions (N, 3) m, velocity (N, 3) m/s, is_fluid (N,) bool (walls and dummies excluded), l0 m.
    Returns {"vtp", "stl", "png" (paths as str, png None if not drawn), "volume_m3", "area_m2",
    "n_vertices", "n_triangles", "width_m", "spacing_m", "level"}.
    """
    pos = _positions(positions)
    n = pos.shape[0]
    vel = np.asarray(velocity, dtype=np.float64)
    if vel.shape != (n, 3):
        raise ValueError(f"velocity: expected shape ({n}, 3) in m/s, got {vel.shape}")
    fluid = np.asarray(is_fluid)
    if fluid.shape != (n,) or fluid.dtype != np.bool_:
        raise ValueError(f"is_fluid: expected a bool array of shape ({n},), got {fluid.dtype} {fluid.shape}")
    if not fluid.any():
        raise ValueError(f"is_fluid: no fluid particles (need at least 1 True among N = {n})")
    if not isinstance(stem, str) or not stem or os.sep in stem or (os.altsep and os.altsep in stem):
        raise ValueError(f"stem: expected a non-empty file name without path separators, got {stem!r}")
    l0, sigma, h = _scales(l0, width, spacing)
    lev = float(level)
    if not 0.0 < lev < 1.0:
        raise ValueError(f"level: must lie in (0, 1) (fluid fraction), got {level!r}")

    fpos, fvel = pos[fluid], vel[fluid]
    field, origin, h = splat(fpos, l0, width=sigma, spacing=h)
    verts, tris = iso_surface(field, origin, h, lev)
    both = vertex_values(verts, fpos, np.column_stack([np.linalg.norm(fvel, axis=1), fvel]), l0, width=sigma)
    speed, u = both[:, 0], both[:, 1:]  # speed is the average of |u|, not |average u|

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {ext: out / f"{stem}.{ext}" for ext in ("vtp", "stl", "png")}
    write_vtp(paths["vtp"], verts, tris, {"speed": speed, "velocity": u})
    write_stl(paths["stl"], verts, tris)
    if png:
        render_png(paths["png"], verts, tris, speed, label="speed", units="m/s", title=title)
    return {
        "vtp": str(paths["vtp"]),
        "stl": str(paths["stl"]),
        "png": str(paths["png"]) if png else None,
        "volume_m3": mesh_volume(verts, tris),
        "area_m2": mesh_area(verts, tris),
        "n_vertices": int(verts.shape[0]),
        "n_triangles": int(tris.shape[0]),
        "width_m": sigma,
        "spacing_m": h,
        "level": lev,
    }
