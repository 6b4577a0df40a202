"""Signed-distance solids for machinery walls: box, plane, cylinder, tube, ring rib, helical rib, and booleans.

Every solid has `dim` (2 or 3) and a vectorised `distance(points) -> (N,)`: the signed distance (m) of each
point of an (N, dim) array to the solid's surface, negative inside the solid. Primitives are frozen dataclasses
placed by `origin` (their centre, or a point on the plane) and `axis` (a unit vector: normalised at
construction, so any non-zero vector will do); every parameter is validated at construction and a bad one
raises ConfigError (a ValueError) naming the class, the field and its allowed range.

Booleans (`Union`, `Difference`, `Intersection`, also as `a | b`, `a - b`, `a & b`) take the min / max of their
operands' distances; `Complement` (`~a`, exact) negates one. The sign is exact everywhere; the magnitude is
exact away from the junctions and a bound near them (|d| never exceeds the true distance: inside a union a point
on the buried seam of two touching solids reads ~0 although it is deep inside). The particle generator
(walls.py) needs only that: a lattice point is in or out by the sign, and no point closer than the layer depth
to the surface is missed (at a seam some deeper points are typed wall rather than dummy; they are harmless)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ..kernel.params import ConfigError, param


# ----------------------------------------------------------------------------------------------- helpers


def _points(points, dim: int) -> np.ndarray:
    """points as a float64 (N, dim) array, or a ValueError naming the shape that was given."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1 and p.shape[0] == dim:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != dim:
        raise ValueError(f"points: shape {p.shape}; a {dim}D solid takes an (N, {dim}) array")
    return p


def _vector(owner: str, name: str, value, dims=(2, 3)) -> tuple[float, ...]:
    """A finite 2- or 3-vector as a tuple of floats (hashable, so the dataclass stays frozen and comparable)."""
    try:
        v = tuple(float(x) for x in value)
    except TypeError:
        raise ConfigError(f"{owner}.{name} = {value!r}: must be a sequence of {' or '.join(map(str, dims))} "
                          "numbers") from None
    if len(v) not in dims or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{owner}.{name} = {value!r}: must be {' or '.join(map(str, dims))} finite numbers (m)")
    return v


def _unit(owner: str, name: str, value, dim: int) -> tuple[float, ...]:
    """`value` normalised to a unit vector of length dim; a zero or non-finite vector is refused."""
    v = _vector(owner, name, value, (dim,))
    n = math.sqrt(sum(x * x for x in v))
    if not n > 1e-12:
        raise ConfigError(f"{owner}.{name} = {value!r}: must be a non-zero {dim}-vector (it is normalised)")
    return tuple(x / n for x in v)


def frame(axis: tuple[float, ...]) -> np.ndarray:
    """Rotation matrix R (columns = local axes, det +1) with its last column along `axis` (a unit vector).

    The smallest rotation taking the world's last axis to `axis` (the identity when they agree; a half-turn
    about x when they are opposite), so local x, y, z form a right-handed frame and a helix keeps its hand."""
    a = np.asarray(axis, dtype=np.float64)
    if a.shape[0] == 2:
        return np.array([[a[1], a[0]], [-a[0], a[1]]])
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, a)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _box2(u: np.ndarray, v: np.ndarray, hu, hv) -> np.ndarray:
    """Exact signed distance to the rectangle |u| <= hu, |v| <= hv (half-sizes may be arrays)."""
    qu, qv = np.abs(u) - hu, np.abs(v) - hv
    return np.hypot(np.maximum(qu, 0.0), np.maximum(qv, 0.0)) + np.minimum(np.maximum(qu, qv), 0.0)


def _box3(u, v, w, hu, hv, hw) -> np.ndarray:
    """Exact signed distance to the box |u| <= hu, |v| <= hv, |w| <= hw."""
    q = np.stack([np.abs(u) - hu, np.abs(v) - hv, np.abs(w) - hw])
    return np.sqrt((np.maximum(q, 0.0) ** 2).sum(axis=0)) + np.minimum(q.max(axis=0), 0.0)


def _check_params(obj, owner: str) -> None:
    """ConfigError for the first declared scalar field (one made with `param`) outside its range."""
    for f in fields(obj):
        spec = f.metadata.get("spec")
        if spec is None:
            continue
        value = getattr(obj, f.name)
        why = spec.check(value)
        if why is None and isinstance(value, bool) and spec.choices is None:
            why = "must be a number"
        if why is not None:
            raise ConfigError(f"{owner}.{f.name} = {value!r}: {why}; allowed {spec.describe()}")


def _check_3d(owner: str, origin: tuple) -> None:
    if len(origin) != 3:
        raise ConfigError(f"{owner}.origin = {origin!r}: {owner} is 3D only (a ring or helix round an axis has no "
                          "2D form); give 3 coordinates, or use a Box for a rib's 2D section")


# ----------------------------------------------------------------------------------------------- base


class Solid:
    """A region of space given by its signed distance (m, negative inside). Subclasses set `dim` and
    `distance`; `|`, `-`, `&`, `~` build the booleans."""

    dim: int

    def distance(self, points) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def contains(self, points) -> np.ndarray:
        """True where distance <= 0 (on the surface counts as inside)."""
        return self.distance(points) <= 0.0

    def __or__(self, other: "Solid") -> "Union":
        return Union(self, other)

    def __sub__(self, other: "Solid") -> "Difference":
        return Difference(self, other)

    def __and__(self, other: "Solid") -> "Intersection":
        return Intersection(self, other)

    def __invert__(self) -> "Complement":
        return Complement(self)


class _Placed(Solid):
    """Shared placement: `origin` (m) and optional `axis` (unit vector, world last axis when None)."""

    def _placement(self, dims=(2, 3), needs_axis=True) -> None:
        owner = type(self).__name__
        _check_params(self, owner)
        origin = _vector(owner, "origin", self.origin, dims)
        object.__setattr__(self, "origin", origin)
        if getattr(self, "axis", None) is not None:
            if not needs_axis:
                raise ConfigError(f"{owner}.axis = {self.axis!r}: a 2D {owner} is round in the plane and has no "
                                  "axis; leave axis unset")
            object.__setattr__(self, "axis", _unit(owner, "axis", self.axis, len(origin)))

    @property
    def dim(self) -> int:
        return len(self.origin)

    def _local(self, points) -> np.ndarray:
        """Points in the solid's frame: origin at 0, last coordinate along the axis (m)."""
        p = _points(points, self.dim) - np.asarray(self.origin)
        axis = getattr(self, "axis", None)
        return p if axis is None else p @ frame(axis)


# ----------------------------------------------------------------------------------------------- primitives


@dataclass(frozen=True)
class Box(_Placed):
    """Rectangle (2D) or cuboid (3D) of full side lengths `size` (m) centred on `origin`; `axis` turns the
    box's last local axis onto it (world-aligned when unset). Exact signed distance."""

    origin: tuple = (0.0, 0.0, 0.0)
    size: tuple = (1.0, 1.0, 1.0)
    axis: tuple | None = None

    def __post_init__(self):
        self._placement()
        size = _vector("Box", "size", self.size, (self.dim,))
        if min(size) <= 0.0:
            raise ConfigError(f"Box.size = {self.size!r}: every side must be in (0, inf) m")
        object.__setattr__(self, "size", size)

    def distance(self, points) -> np.ndarray:
        q = np.abs(self._local(points)) - 0.5 * np.asarray(self.size)
        return np.sqrt((np.maximum(q, 0.0) ** 2).sum(axis=1)) + np.minimum(q.max(axis=1), 0.0)


@dataclass(frozen=True)
class Plane(_Placed):
    """Half-space behind a plane (a line in 2D) through `origin` whose unit `normal` points out of the solid,
    into the fluid: distance = (p - origin) . normal (m), exact."""

    origin: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        self._placement()
        object.__setattr__(self, "normal", _unit("Plane", "normal", self.normal, self.dim))

    def distance(self, points) -> np.ndarray:
        return (_points(points, self.dim) - np.asarray(self.origin)) @ np.asarray(self.normal)


@dataclass(frozen=True)
class Cylinder(_Placed):
    """Solid cylinder of `radius` (m) round `axis` through `origin`, of `length` (m) centred on `origin`
    (infinite when unset); in 2D a disc (no axis, no length). Exact signed distance."""

    origin: tuple = (0.0, 0.0, 0.0)
    radius: float = param(1.0, lo=0.0, lo_open=True, unit="m", doc="radius")
    axis: tuple | None = None
    length: float | None = param(None, lo=0.0, lo_open=True, unit="m", optional=True, doc="axial length")

    def __post_init__(self):
        self._placement(needs_axis=len(tuple(self.origin)) == 3)
        if self.dim == 2 and self.length is not None:
            raise ConfigError(f"Cylinder.length = {self.length!r}: a 2D cylinder is a disc; leave length unset")

    def distance(self, points) -> np.ndarray:
        q = self._local(points)
        if self.dim == 2:
            return np.hypot(q[:, 0], q[:, 1]) - self.radius
        radial = np.hypot(q[:, 0], q[:, 1]) - self.radius
        if self.length is None:
            return radial
        return _capped(radial, np.abs(q[:, 2]) - 0.5 * self.length)


def _capped(radial: np.ndarray, axial: np.ndarray) -> np.ndarray:
    """Exact distance of a solid of revolution cut square at both ends, from its radial and axial excesses."""
    return np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0)) + np.minimum(np.maximum(radial, axial), 0.0)


@dataclass(frozen=True)
class Tube(_Placed):
    """Thick-walled tube inner_radius <= r <= outer_radius (m) round `axis` through `origin`, `length` (m)
    centred on `origin` (infinite when unset); in 2D an annulus. Exact signed distance."""

    origin: tuple = (0.0, 0.0, 0.0)
    inner_radius: float = param(1.0, lo=0.0, unit="m", doc="bore radius")
    outer_radius: float = param(1.5, lo=0.0, lo_open=True, unit="m", doc="outside radius")
    axis: tuple | None = None
    length: float | None = param(None, lo=0.0, lo_open=True, unit="m", optional=True, doc="axial length")

    def __post_init__(self):
        self._placement(needs_axis=len(tuple(self.origin)) == 3)
        if self.outer_radius <= self.inner_radius:
            raise ConfigError(f"Tube.outer_radius = {self.outer_radius!r}: must exceed inner_radius = "
                              f"{self.inner_radius!r}; allowed in ({self.inner_radius:g}, inf) m")
        if self.dim == 2 and self.length is not None:
            raise ConfigError(f"Tube.length = {self.length!r}: a 2D tube is an annulus; leave length unset")

    def distance(self, points) -> np.ndarray:
        q = self._local(points)
        r = np.hypot(q[:, 0], q[:, 1])
        mid, half = 0.5 * (self.inner_radius + self.outer_radius), 0.5 * (self.outer_radius - self.inner_radius)
        radial = np.abs(r - mid) - half
        if self.dim == 2 or self.length is None:
            return radial
        return _capped(radial, np.abs(q[:, 2]) - 0.5 * self.length)


_DIRECTIONS = ("inward", "outward")


def _rib_radii(owner: str, radius: float, height: float, direction: str) -> tuple[float, float]:
    """(inner, outer) radius (m) of a rib standing `height` on a tube wall of base `radius`."""
    if direction not in _DIRECTIONS:
        raise ConfigError(f"{owner}.direction = {direction!r}: allowed one of: inward, outward")
    if direction == "inward":
        if height >= radius:
            raise ConfigError(f"{owner}.height = {height!r}: an inward rib on radius {radius:g} m must be lower "
                              f"than the radius; allowed in (0, {radius:g}) m")
        return radius - height, radius
    return radius, radius + height


@dataclass(frozen=True)
class RingRib(_Placed):
    """Annular weir: a ring of rectangular section standing on a tube wall of base `radius` (m), `height` (m)
    radially ("inward" towards the axis, as in a drum, or "outward", as on a shaft) and `width` (m) along
    `axis`, centred on `origin`. 3D only; exact signed distance (a solid of revolution)."""

    origin: tuple = (0.0, 0.0, 0.0)
    axis: tuple | None = None
    radius: float = param(1.0, lo=0.0, lo_open=True, unit="m", doc="base radius on the tube wall")
    height: float = param(0.1, lo=0.0, lo_open=True, unit="m", doc="radial height")
    width: float = param(0.1, lo=0.0, lo_open=True, unit="m", doc="axial width")
    direction: str = param("inward", choices=_DIRECTIONS, doc="inward (drum) or outward (shaft)")

    def __post_init__(self):
        _check_3d("RingRib", tuple(self.origin))
        self._placement(dims=(3,))
        _rib_radii("RingRib", self.radius, self.height, self.direction)

    def distance(self, points) -> np.ndarray:
        q = self._local(points)
        lo, hi = _rib_radii("RingRib", self.radius, self.height, self.direction)
        r = np.hypot(q[:, 0], q[:, 1])
        return _box2(r - 0.5 * (lo + hi), q[:, 2], 0.5 * (hi - lo), 0.5 * self.width)


_HANDS = ("right", "left")


@dataclass(frozen=True)
class HelicalRib(_Placed):
    """Helical rib of rectangular section wound on a tube wall of base `radius` (m): `pitch` (m per turn),
    `height` (m, radial: "inward" or "outward"), `width` (m, axial), `handedness` "right" (advances along
    +axis turning anticlockwise seen from +axis) or "left"; `turns` or `length` (m, axial extent of its centre
    line) centred on `origin`, endless when both are unset. Its centre line crosses the frame's local x axis
    (see `frame`) at the origin's axial station. 3D only.

    Distance: the rectangle distance in the local (radial, across-turn, along-helix) frame at the point's own
    radius, turn axial offsets scaled by r / sqrt(r^2 + c^2) with c = pitch / 2 pi. Exact sign and exact on the
    radial faces; on the flanks within 1e-6 of the distance to the true helicoids at width / radius = 0.2 (tests,
    against a minimised distance); the ends are cut square to the helix, and near them the distance can change
    up to ~7 % faster than the true one (tests: 1.065 m per m at most, 1.0003 on an endless rib)."""

    origin: tuple = (0.0, 0.0, 0.0)
    axis: tuple | None = None
    radius: float = param(1.0, lo=0.0, lo_open=True, unit="m", doc="base radius on the tube wall")
    pitch: float = param(0.5, lo=0.0, lo_open=True, unit="m", doc="axial advance per turn")
    height: float = param(0.1, lo=0.0, lo_open=True, unit="m", doc="radial height")
    width: float = param(0.1, lo=0.0, lo_open=True, unit="m", doc="axial width (less than the pitch)")
    handedness: str = param("right", choices=_HANDS, doc="right- or left-handed")
    turns: float | None = param(None, lo=0.0, lo_open=True, optional=True, doc="number of turns")
    length: float | None = param(None, lo=0.0, lo_open=True, unit="m", optional=True,
                                 doc="axial extent of the centre line (instead of turns)")
    direction: str = param("inward", choices=_DIRECTIONS, doc="inward (drum, screw barrel) or outward (screw)")

    def __post_init__(self):
        _check_3d("HelicalRib", tuple(self.origin))
        self._placement(dims=(3,))
        _rib_radii("HelicalRib", self.radius, self.height, self.direction)
        if self.width >= self.pitch:
            raise ConfigError(f"HelicalRib.width = {self.width!r}: turns would merge at pitch {self.pitch:g} m; "
                              f"allowed in (0, {self.pitch:g}) m")
        if self.turns is not None and self.length is not None:
            raise ConfigError(f"HelicalRib.length = {self.length!r}: give turns = {self.turns!r} or length, not both")

    @property
    def total_turns(self) -> float | None:
        """Turns of the centre line (None when endless)."""
        if self.length is not None:
            return self.length / self.pitch
        return self.turns

    def distance(self, points) -> np.ndarray:
        q = self._local(points)
        lo, hi = _rib_radii("HelicalRib", self.radius, self.height, self.direction)
        c = self.pitch / (2.0 * math.pi) * (1.0 if self.handedness == "right" else -1.0)
        r = np.hypot(q[:, 0], q[:, 1])
        theta = np.arctan2(q[:, 1], q[:, 0])
        z = q[:, 2]
        s = np.sqrt(r * r + c * c)  # length of the helix tangent per radian at radius r (m)
        k0 = np.floor((z / c - theta) / (2.0 * math.pi))
        turns = self.total_turns
        candidates = [k0, k0 + 1.0]  # the two turns bracketing the point axially: the nearest of an endless rib
        if turns is not None:  # beyond an end: the end turns at the point's angle, last in and first out
            k_lo = np.ceil((-math.pi * turns - theta) / (2.0 * math.pi))
            k_hi = np.floor((math.pi * turns - theta) / (2.0 * math.pi))
            candidates += [k_lo - 1.0, k_lo, k_hi, k_hi + 1.0]
        best = np.full(r.shape, np.inf)
        for k in candidates:
            phi = theta + 2.0 * math.pi * k
            dz = z - c * phi
            u = r - 0.5 * (lo + hi)
            v = r * dz / s  # across the turn, normal to the centre line within the cylinder r
            half_v = 0.5 * self.width * r / s
            if turns is None:
                d = _box2(u, v, 0.5 * (hi - lo), half_v)
            else:
                t = phi * s + c * dz / s  # along the helix from the centre station (m)
                d = _box3(u, v, t, 0.5 * (hi - lo), half_v, math.pi * turns * s)
            best = np.minimum(best, d)
        return best


# ----------------------------------------------------------------------------------------------- booleans


def _operands(owner: str, solids) -> tuple:
    solids = tuple(solids)
    if not solids:
        raise ConfigError(f"{owner}: needs at least one solid")
    for s in solids:
        if not isinstance(s, Solid):
            raise ConfigError(f"{owner}: operand {s!r} is not a Solid")
    dims = {s.dim for s in solids}
    if len(dims) != 1:
        raise ConfigError(f"{owner}: operands mix {sorted(dims)}D solids; all must share one dimension")
    return solids


@dataclass(frozen=True, init=False)
class _Combination(Solid):
    """Several solids of one dimension combined by a reduction of their distances (``_reduce``)."""

    solids: tuple = field(default=())

    def __init__(self, *solids: Solid):
        object.__setattr__(self, "solids", _operands(type(self).__name__, solids))

    @property
    def dim(self) -> int:
        return self.solids[0].dim

    def distance(self, points) -> np.ndarray:
        return self._reduce([s.distance(points) for s in self.solids], axis=0)


@dataclass(frozen=True, init=False)
class Union(_Combination):
    """Everything inside any operand: min of the distances (exact outside, a bound inside near seams)."""

    _reduce = staticmethod(np.min)


@dataclass(frozen=True, init=False)
class Intersection(_Combination):
    """Everything inside every operand: max of the distances (exact inside away from edges, a bound outside)."""

    _reduce = staticmethod(np.max)


@dataclass(frozen=True, init=False)
class Difference(Solid):
    """`base` minus every cut: max(d_base, -d_cut...) (exact sign, a bound near the cut's edges)."""

    base: Solid = None
    cuts: tuple = field(default=())

    def __init__(self, base: Solid, *cuts: Solid):
        ops = _operands("Difference", (base, *cuts))
        if not cuts:
            raise ConfigError("Difference: needs a base and at least one solid to cut from it")
        object.__setattr__(self, "base", ops[0])
        object.__setattr__(self, "cuts", ops[1:])

    @property
    def dim(self) -> int:
        return self.base.dim

    def distance(self, points) -> np.ndarray:
        return np.max([self.base.distance(points)] + [-c.distance(points) for c in self.cuts], axis=0)


@dataclass(frozen=True, init=False)
class Complement(Solid):
    """Everything outside `solid`: its distance negated (exact). The natural wall of a fluid space: walls.py
    keeps only the layers within the dummy depth, so `~Cylinder(...)` is a drum wall with no outer skin, where a
    finite Tube would also get a wall layer on its outside face."""

    solid: Solid = None

    def __init__(self, solid: Solid):
        object.__setattr__(self, "solid", _operands("Complement", (solid,))[0])

    @property
    def dim(self) -> int:
        return self.solid.dim

    def distance(self, points) -> np.ndarray:
        return -self.solid.distance(points)


PRIMITIVES = {cls.__name__: cls for cls in (Box, Plane, Cylinder, Tube, RingRib, HelicalRib)}
"""Primitive solids by class name."""

__all__ = ["Solid", "Box", "Plane", "Cylinder", "Tube", "RingRib", "HelicalRib", "Union", "Intersection",
           "Difference", "Complement", "PRIMITIVES", "frame"]
