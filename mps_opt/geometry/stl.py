"""STL import: a closed, manifold triangle mesh -> a signed-distance solid (m) that walls.py turns into particles.

Reading goes through numpy-stl (PyPI `numpy-stl`, import name `stl`, 4.x): a small, maintained, numpy-native
reader of binary and ASCII STL with format detection, which a hand parser would have to get right for the odd
files (binary files whose header starts with "solid", CRLF line ends, upper-case keywords); the larger
alternative, trimesh, brings a whole mesh-processing stack for one function. numpy-stl neither welds vertices
nor counts the bad edges of an open mesh, so both are done here.

Checks (refused with one line naming the problem and its count): every edge shared by exactly two triangles
that traverse it in opposite directions, i.e. closed, manifold and consistently oriented; no degenerate
triangle. Vertices are welded by exact coordinate equality, as STL writers repeat shared corners bit for bit.

Distance: |d| is the distance to the nearest triangle (closest point on a triangle, Ericson 2005, section
5.1.5), searched per spatial block of points among the triangles that can be nearest (bounding-box pruning);
the sign is that of the angle-weighted pseudonormal of the nearest feature (Baerentzen & Aanaes 2005), exact for
the closed manifold meshes the check lets through and free once the nearest triangle is known. The generalized
winding number (Jacobson, Kavan & Sorkine-Hornung 2013: the triangles' solid angles, Van Oosterom & Strackee
1983, over 4 pi) is there too as an independent inside test, but it costs O(points x triangles) with no pruning,
so the tests use it to check the pseudonormal sign rather than the distance using it. All vectorised numpy over
blocks of at most `chunk` (points x triangles) pairs; an inside-out mesh (negative volume) reads the same."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .solids import Solid


class MeshError(ValueError):
    """An STL file that cannot be read or is not a closed manifold mesh; the message is one line."""


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """Welded triangle mesh: vertices (V, 3) m, faces (F, 3) vertex indices in the file's winding order."""

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "mesh"

    @classmethod
    def from_triangles(cls, triangles, name: str = "mesh") -> "TriangleMesh":
        """Weld an (F, 3, 3) array of triangle corners (m) by exact coordinate equality."""
        tri = np.asarray(triangles, dtype=np.float64)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or tri.shape[0] == 0:
            raise MeshError(f"{name}: expected an (F, 3, 3) array of triangle corners, got shape {tri.shape}")
        if not np.all(np.isfinite(tri)):
            raise MeshError(f"{name}: {int((~np.isfinite(tri)).any(axis=(1, 2)).sum())} triangles have "
                            "non-finite coordinates")
        verts, inverse = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
        return cls(verts, inverse.reshape(-1, 3).astype(np.int64), name)

    def edge_problems(self) -> dict[str, int]:
        """Counts of bad edges and faces: open (one triangle), non_manifold (more than two), misoriented (two
        triangles running the same way), degenerate (triangles with a repeated vertex)."""
        f = self.faces
        degenerate = int(((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])).sum())
        directed = np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2)
        directed = directed[directed[:, 0] != directed[:, 1]]
        undirected = np.sort(directed, axis=1)
        keys, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
        orient = np.zeros(keys.shape[0], dtype=np.int64)
        np.add.at(orient, inverse.reshape(-1), np.where(directed[:, 0] < directed[:, 1], 1, -1))
        return {"open": int((counts == 1).sum()), "non_manifold": int((counts > 2).sum()),
                "misoriented": int(((counts == 2) & (orient != 0)).sum()), "degenerate": degenerate}

    def check_closed(self) -> None:
        """MeshError (one line, with the counts) unless the mesh is closed, manifold and consistently oriented."""
        bad = {k: v for k, v in self.edge_problems().items() if v}
        if not bad:
            return
        words = {"open": "open edges (used by one triangle: the surface has a hole)",
                 "non_manifold": "non-manifold edges (used by more than two triangles)",
                 "misoriented": "edges whose two triangles run the same way (inconsistent orientation)",
                 "degenerate": "degenerate triangles (a repeated corner)"}
        parts = "; ".join(f"{n} {words[k]}" for k, n in bad.items())
        raise MeshError(f"{self.name}: not a closed manifold mesh, refused (its inside is undefined): {parts}")

    def signed_volume(self) -> float:
        """Enclosed volume (m^3), positive when the triangles wind anticlockwise seen from outside."""
        a, b, c = (self.vertices[self.faces[:, i]] for i in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def read_stl(path) -> TriangleMesh:
    """Triangles of a binary or ASCII STL file (numpy-stl), welded; MeshError if it cannot be read."""
    from stl import mesh as stl_mesh  # numpy-stl

    path = Path(path)
    try:
        m = stl_mesh.Mesh.from_file(str(path), calculate_normals=False)
    except Exception as exc:  # numpy-stl raises several types for unreadable files
        raise MeshError(f"{path}: not a readable STL file ({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    if m.vectors.shape[0] == 0:
        raise MeshError(f"{path}: the STL file holds no triangles")
    return TriangleMesh.from_triangles(m.vectors, name=str(path))


REGIONS = ("vertex a", "vertex b", "edge ab", "vertex c", "edge ac", "edge bc", "face")
"""Closest-feature codes 0..6 of a point on a triangle, in Ericson's test order."""


def _closest(p: np.ndarray, t: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(squared distance m^2, closest-feature code, v, w) from every point (C, 3) to every triangle, each (C, T):
    the closest point is a + v (b - a) + w (c - a) (Ericson 2005, 5.1.5). Written with matrix products of the
    points against per-triangle vectors, so no (C, T, 3) array is made."""
    pab, pac, pa = p @ t["ab"].T, p @ t["ac"].T, p @ t["a"].T
    d1, d2 = pab - t["a_ab"], pac - t["a_ac"]
    d3, d4 = pab - t["b_ab"], pac - t["b_ac"]
    d5, d6 = pab - t["c_ab"], pac - t["c_ac"]
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        den = va + vb + vc
        f_v, f_w = vb / den, vc / den
    regions = [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (vc <= 0) & (d1 >= 0) & (d3 <= 0),
               (d6 >= 0) & (d5 <= d6), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
               (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)]
    code = np.select(regions, list(range(6)), 6).astype(np.int8)
    v = np.select(regions, [0.0, 1.0, t_ab, 0.0, 0.0, 1.0 - t_bc], f_v)
    w = np.select(regions, [0.0, 0.0, 0.0, 1.0, t_ac, t_bc], f_w)
    pp = (p * p).sum(axis=1)[:, None]
    ap2 = pp - 2.0 * pa + t["aa"]  # |p - a|^2
    d2sq = ap2 - 2.0 * v * d1 - 2.0 * w * d2 + v * v * t["abab"] + 2.0 * v * w * t["abac"] + w * w * t["acac"]
    return np.maximum(d2sq, 0.0), code, v, w


def _winding(p: np.ndarray, t: dict) -> np.ndarray:
    """Generalized winding number of the mesh at every point (C,): sum of solid angles / 4 pi."""
    pp = (p * p).sum(axis=1)[:, None]
    pa, pb, pc = p @ t["a"].T, p @ t["b"].T, p @ t["c"].T
    la = np.sqrt(np.maximum(pp - 2.0 * pa + t["aa"], 0.0))
    lb = np.sqrt(np.maximum(pp - 2.0 * pb + t["bb"], 0.0))
    lc = np.sqrt(np.maximum(pp - 2.0 * pc + t["cc"], 0.0))
    ab = t["a_b"] - pa - pb + pp  # (a - p).(b - p)
    bc = t["b_c"] - pb - pc + pp
    ca = t["c_a"] - pc - pa + pp
    det = t["a_n"] - p @ t["n"].T  # (a - p).((b - a) x (c - a)) = det[a-p, b-p, c-p]
    den = la * lb * lc + ab * lc + bc * la + ca * lb
    return (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * math.pi)


def _pseudonormals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 7, 3) normal of each closest-feature code per triangle: angle-weighted vertex normals, edge normals
    (sum of the two faces'), the face normal (Baerentzen & Aanaes 2005); outward for anticlockwise winding."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    corner = np.zeros((vertices.shape[0], 3))
    for i, (p, q, r) in enumerate(((a, b, c), (b, c, a), (c, a, b))):
        e1, e2 = q - p, r - p
        angle = np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=1), np.einsum("ij,ij->i", e1, e2))
        np.add.at(corner, faces[:, i], angle[:, None] * n)
    pairs = np.sort(faces[:, [0, 1, 0, 2, 1, 2]].reshape(-1, 3, 2), axis=2).reshape(-1, 2)  # ab, ac, bc
    _, edge_id = np.unique(pairs, axis=0, return_inverse=True)
    edge = np.zeros((edge_id.max() + 1, 3))
    np.add.at(edge, edge_id.reshape(-1), np.repeat(n, 3, axis=0))
    e = edge[edge_id.reshape(-1, 3)]
    return np.stack([corner[faces[:, 0]], corner[faces[:, 1]], e[:, 0], corner[faces[:, 2]], e[:, 1], e[:, 2], n],
                    axis=1)


@dataclass(frozen=True, eq=False)
class MeshSolid(Solid):
    """The inside of a closed triangle mesh as a 3D solid: signed distance (m), negative inside.

    Build with `load_stl(path)` or `MeshSolid(TriangleMesh(...))`; refuses an open or non-manifold mesh.
    `chunk` bounds the (points x triangles) pairs held at once (memory ~ 30 x 8 bytes each)."""

    mesh: TriangleMesh
    chunk: int = 400_000
    _tri: dict = field(init=False, repr=False)

    def __post_init__(self):
        self.mesh.check_closed()
        if not (isinstance(self.chunk, int) and self.chunk >= 1):
            raise MeshError(f"MeshSolid.chunk = {self.chunk!r}: must be an integer >= 1 (point x triangle pairs)")
        from scipy.spatial import cKDTree

        centre = self.mesh.vertices.mean(axis=0)  # distances from a local origin: no cancellation far from 0
        v = self.mesh.vertices - centre
        f = self.mesh.faces
        a, b, c = (v[f[:, i]] for i in range(3))
        ab, ac = b - a, c - a
        n = np.cross(ab, ac)
        dot = lambda x, y: np.einsum("ij,ij->i", x, y)[None, :]  # noqa: E731
        tri = dict(a=a, b=b, c=c, ab=ab, ac=ac, n=n, aa=dot(a, a), bb=dot(b, b), cc=dot(c, c),
                   a_b=dot(a, b), b_c=dot(b, c), c_a=dot(c, a), a_n=dot(a, n), a_ab=dot(a, ab), a_ac=dot(a, ac),
                   b_ab=dot(b, ab), b_ac=dot(b, ac), c_ab=dot(c, ab), c_ac=dot(c, ac), abab=dot(ab, ab),
                   abac=dot(ab, ac), acac=dot(ac, ac))
        orientation = 1.0 if self.mesh.signed_volume() >= 0.0 else -1.0  # an inside-out mesh reads the same
        extra = dict(centre=centre, lo=np.minimum(np.minimum(a, b), c), hi=np.maximum(np.maximum(a, b), c),
                     normals=orientation * _pseudonormals(v, f),
                     samples=cKDTree(np.concatenate([v, (a + b + c) / 3.0])))
        object.__setattr__(self, "_tri", {**tri, **extra})

    @property
    def dim(self) -> int:
        return 3

    def winding_number(self, points) -> np.ndarray:
        """Generalized winding number (dimensionless) at each point: 1 inside, 0 outside (Jacobson et al. 2013);
        O(points x triangles), chunked. Used by the tests as an independent inside test."""
        p = self._centred(points)
        step = max(1, self.chunk // self.mesh.faces.shape[0])
        return np.concatenate([_winding(p[s:s + step], self._tri) for s in range(0, p.shape[0], step)]
                              or [np.zeros(0)])

    def distance(self, points) -> np.ndarray:
        """Distance to the nearest triangle, negative inside, signed by the angle-weighted pseudonormal of the
        nearest feature (exact for a closed manifold mesh, Baerentzen & Aanaes 2005; agrees with the winding
        number, tests). Points go in spatial blocks of ~64; a block tests only the triangles whose bounding box
        lies within its farthest point's upper bound (distance to the nearest vertex or centroid), which keeps
        the exact answer at a cost near O(points x triangles nearby)."""
        p = self._centred(points)
        out = np.empty(p.shape[0])
        if p.shape[0] == 0:
            return out
        t = self._tri
        upper = t["samples"].query(p)[0]
        lo = p.min(axis=0)
        extent = np.maximum(p.max(axis=0) - lo, 1e-12)
        cell = max(float(np.prod(extent) / p.shape[0] * 64.0) ** (1.0 / 3.0), float(extent.max()) / 1e4, 1e-12)
        cells = np.floor((p - lo) / cell).astype(np.int64)
        key = np.ravel_multi_index(cells.T, tuple(cells.max(axis=0) + 1))
        order = np.argsort(key, kind="stable")
        starts = np.flatnonzero(np.diff(key[order], prepend=-1))
        for s, e in zip(starts, np.append(starts[1:], len(order))):  # loop over blocks, vectorised within
            idx = order[s:e]
            q = p[idx]
            gap = np.maximum(0.0, np.maximum(t["lo"] - q.max(axis=0), q.min(axis=0) - t["hi"]))
            near = np.flatnonzero((gap * gap).sum(axis=1) <= upper[idx].max() ** 2 * (1.0 + 1e-9) + 1e-30)
            sub = {k: (val[:, near] if k in _ROW else val[near]) for k, val in t.items() if k in _PER_TRIANGLE}
            step = max(1, self.chunk // len(near))
            for c0 in range(0, len(idx), step):
                out[idx[c0:c0 + step]] = self._signed(q[c0:c0 + step], sub)
        return out

    @staticmethod
    def _signed(q: np.ndarray, t: dict) -> np.ndarray:
        d2, code, v, w = _closest(q, t)
        k = np.argmin(d2, axis=1)
        rows = np.arange(q.shape[0])
        vk, wk = v[rows, k][:, None], w[rows, k][:, None]
        closest = t["a"][k] + vk * t["ab"][k] + wk * t["ac"][k]
        side = np.einsum("ij,ij->i", q - closest, t["normals"][k, code[rows, k]])
        return np.copysign(np.sqrt(d2[rows, k]), side) * (side != 0.0)

    def _centred(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points: shape {p.shape}; a mesh solid takes an (N, 3) array")
        return p - self._tri["centre"]


_ROW = {"aa", "bb", "cc", "a_b", "b_c", "c_a", "a_n", "a_ab", "a_ac", "b_ab", "b_ac", "c_ab", "c_ac", "abab",
        "abac", "acac"}
"""Per-triangle scalars stored as (1, T) rows (they broadcast against (C, T) blocks)."""
_PER_TRIANGLE = _ROW | {"a", "b", "c", "ab", "ac", "n", "normals"}


def load_stl(path) -> MeshSolid:
    """The solid inside a closed STL mesh (m); MeshError (one line) for an unreadable, open or non-manifold one."""
    return MeshSolid(read_stl(path))
