"""What a scene file measures: zones, a registry of kinds (ZONES[kind] -> zone class).

Every zone kind is a frozen dataclass with `parse(table, where, context)` (checked at the edge: unknown keys
refused with the nearest one, ranges named) and `start()` -> a meter for one run, whose `measure(sample)`
returns this sample's values {quantity: float} and `summary(t, series, window)` the run's metrics
{metric: float}; the scene's sampler prefixes both with the zone's name (`outlet_flux`). Volumes are the
number-density volumes of scenes.fluid_volume (m^3, m^2 in 2D), directions follow the scene's gravity.

Kinds: volume (fluid volume inside a region and its share of all the fluid), flux (volume crossing a plane
between samples, optionally within a disc), depth (fluid depth at a station along a direction), surface_tilt
(angle between the free surface's best-fit plane and the plane normal to gravity), hydrostatic (pressure
against rho |g| x depth along gravity), wall_film (thickness of the fluid lining a cylindrical wall by angle;
scenes.film_zone), axial (fluid volume by slice along an axis and the ring radius it makes; scenes.axial_zone)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..geometry.solids import Solid
from .file_fields import check_keys, name, number, required, unit_vector, vector
from .solid_tables import SolidContext, region_from


@dataclass(frozen=True)
class ZoneContext:
    """Parse-time context: the solids' context and the unit vector up = -g/|g|."""

    solids: SolidContext
    up: tuple

    @property
    def dim(self) -> int:
        return self.solids.dim


@dataclass(frozen=True)
class Sample:
    """One sample time: particle arrays (SI), fluid mask, free-surface flags, each particle's number-density
    volume (m^d), spacing l0 (m), up = -g/|g|, |g| (m/s^2) and rho (kg/m^3)."""

    t: float
    pos: np.ndarray
    vel: np.ndarray
    p: np.ndarray
    dirichlet: np.ndarray
    fluid: np.ndarray
    volumes: np.ndarray
    l0: float
    up: np.ndarray
    g: float
    rho: float

    def inside(self, region: Solid | None, mask: np.ndarray) -> np.ndarray:
        """mask restricted to the particles inside `region` (all of mask when None)."""
        if region is None:
            return mask
        out = np.zeros_like(mask)
        idx = np.flatnonzero(mask)
        out[idx] = region.distance(self.pos[idx]) < 0.0
        return out


def _window_mean(x: np.ndarray, window: np.ndarray) -> float:
    w = window & np.isfinite(x)
    return float(np.mean(x[w])) if w.any() else float("nan")


class _Stateless:
    """A zone whose meter is itself (no state between samples)."""

    def start(self):
        return self


# --------------------------------------------------------------------------------------------------- volume


@dataclass(frozen=True)
class VolumeZone(_Stateless):
    """Fluid volume inside `region` (m^d) and its share of all the fluid's volume (dimensionless)."""

    name: str
    region: Solid
    keys = ("name", "kind", "geometry", "box")

    @classmethod
    def parse(cls, t: Mapping[str, Any], where: str, ctx: ZoneContext) -> "VolumeZone":
        check_keys(t, cls.keys, where)
        return cls(name(required(t, "name", where), f"{where}.name"), region_from(t, where, ctx.solids))

    def measure(self, s: Sample) -> dict[str, float]:
        v = float(s.volumes[s.inside(self.region, s.fluid)].sum())
        total = float(s.volumes[s.fluid].sum())
        return {"volume": v, "share": v / total if total > 0.0 else float("nan")}

    def summary(self, t, series, window) -> dict[str, float]:
        return {"volume": _window_mean(series["volume"], window), "volume_final": float(series["volume"][-1]),
                "volume_share": _window_mean(series["share"], window)}


# ----------------------------------------------------------------------------------------------------- flux


@dataclass(frozen=True)
class FluxZone:
    """Volume flux (m^3/s; m^2/s in 2D) through the plane through `point` with unit `normal`, within `radius`
    (m) of the point if given (a disc; a segment in 2D): the volumes of the fluid particles whose side of the
    plane changed since the previous sample (+ along the normal, - against it), where the straight path between
    the two samples crosses within the disc, over the time between the samples. A particle that crosses and
    comes back between two samples is not seen: sample at least every l0 / |u|."""

    name: str
    point: tuple
    normal: tuple
    radius: float | None = None
    keys = ("name", "kind", "point", "normal", "radius")

    @classmethod
    def parse(cls, t, where, ctx):
        check_keys(t, cls.keys, where)
        radius = t.get("radius")
        return cls(name(required(t, "name", where), f"{where}.name"), vector(required(t, "point", where), f"{where}.point", ctx.dim),
                   unit_vector(required(t, "normal", where), f"{where}.normal", ctx.dim),
                   None if radius is None else number(radius, f"{where}.radius", 0.0, None, lo_open=True, unit="m"))

    def start(self):
        return _FluxMeter(self)


class _FluxMeter:
    def __init__(self, zone: FluxZone):
        self.z = zone
        self.prev = None
        self.crossed = 0.0

    def measure(self, s: Sample) -> dict[str, float]:
        point, normal = np.asarray(self.z.point), np.asarray(self.z.normal)
        side = (s.pos - point) @ normal
        flux = 0.0
        if self.prev is not None:
            t0, pos0, side0, fluid0 = self.prev
            both = fluid0 & s.fluid
            forward = both & (side0 < 0.0) & (side >= 0.0)
            backward = both & (side0 >= 0.0) & (side < 0.0)
            crossing = np.flatnonzero(forward | backward)
            if self.z.radius is not None and crossing.size:
                a, b = side0[crossing], side[crossing]
                x = pos0[crossing] + (a / (a - b))[:, None] * (s.pos[crossing] - pos0[crossing]) - point
                lateral = x - (x @ normal)[:, None] * normal
                crossing = crossing[np.sqrt((lateral**2).sum(axis=1)) <= self.z.radius]
            dv = float(np.sum(np.where(forward[crossing], 1.0, -1.0) * s.volumes[crossing]))
            self.crossed += dv
            flux = dv / (s.t - t0) if s.t > t0 else float("nan")
        self.prev = (s.t, s.pos.copy(), side, s.fluid.copy())
        return {"flux": flux, "crossed": self.crossed}

    def summary(self, t, series, window) -> dict[str, float]:
        idx = np.flatnonzero(window)
        crossed = series["crossed"]
        mean = float("nan")
        if idx.size >= 2 and t[idx[-1]] > t[idx[0]]:
            mean = float((crossed[idx[-1]] - crossed[idx[0]]) / (t[idx[-1]] - t[idx[0]]))
        return {"flux": mean, "crossed_volume": float(crossed[-1])}


# ---------------------------------------------------------------------------------------------------- depth


@dataclass(frozen=True)
class DepthZone(_Stateless):
    """Fluid depth (m) at a station: along the unit `direction` (default up, -g/|g|) from `point` (on the
    bottom), the farthest fluid-particle centre within `radius` (m, default l0) of that line, plus l0/2 (the
    surface convention of mps_opt.metrics); 0 when no fluid is there."""

    name: str
    point: tuple
    direction: tuple
    radius: float | None = None
    keys = ("name", "kind", "point", "direction", "radius")

    @classmethod
    def parse(cls, t, where, ctx):
        check_keys(t, cls.keys, where)
        d = t.get("direction")
        radius = t.get("radius")
        return cls(name(required(t, "name", where), f"{where}.name"), vector(required(t, "point", where), f"{where}.point", ctx.dim),
                   ctx.up if d is None else unit_vector(d, f"{where}.direction", ctx.dim),
                   None if radius is None else number(radius, f"{where}.radius", 0.0, None, lo_open=True, unit="m"))

    def measure(self, s: Sample) -> dict[str, float]:
        d = np.asarray(self.direction)
        x = s.pos[s.fluid] - np.asarray(self.point)
        along = x @ d
        lateral = np.sqrt(np.maximum((x**2).sum(axis=1) - along**2, 0.0))
        near = (lateral < (self.radius if self.radius is not None else s.l0)) & (along > -0.5 * s.l0)
        return {"depth": float(along[near].max() + 0.5 * s.l0) if near.any() else 0.0}

    def summary(self, t, series, window) -> dict[str, float]:
        return {"depth": _window_mean(series["depth"], window), "depth_final": float(series["depth"][-1])}


# --------------------------------------------------------------------------------------------- surface tilt


@dataclass(frozen=True)
class SurfaceTiltZone(_Stateless):
    """Angle (degrees) between the free surface and the plane normal to gravity: the normal of the total-least-
    squares plane (line in 2D) through the free-surface fluid particles in `region` (everywhere by default)
    against up = -g/|g|. 0 for a still surface; NaN with fewer than dim + 1 surface particles."""

    name: str
    region: Solid | None = None
    keys = ("name", "kind", "geometry", "box")

    @classmethod
    def parse(cls, t, where, ctx):
        check_keys(t, cls.keys, where)
        return cls(name(required(t, "name", where), f"{where}.name"), region_from(t, where, ctx.solids, needed=False))

    def measure(self, s: Sample) -> dict[str, float]:
        x = s.pos[s.inside(self.region, s.fluid & s.dirichlet)]
        if x.shape[0] < x.shape[1] + 1:
            return {"tilt_deg": float("nan")}
        normal = np.linalg.svd(x - x.mean(axis=0), full_matrices=False)[2][-1]
        return {"tilt_deg": math.degrees(math.acos(min(1.0, abs(float(normal @ s.up)))))}

    def summary(self, t, series, window) -> dict[str, float]:
        return {"tilt_deg": _window_mean(series["tilt_deg"], window), "tilt_deg_final": float(series["tilt_deg"][-1])}


# ---------------------------------------------------------------------------------------------- hydrostatic


@dataclass(frozen=True)
class HydrostaticZone(_Stateless):
    """Pressure against hydrostatics along gravity in `region` (everywhere by default), over the inner
    (non-surface) fluid particles: depth along gravity = H - x.up with H the mean height along up of the
    free-surface particles + l0/2. gradient_error_pct: |s / (rho |g|) - 1| x 100 of the least-squares slope s of
    p against that depth; scatter_pct: RMS of p - rho |g| depth / (rho |g| D) x 100, D the deepest depth."""

    name: str
    region: Solid | None = None
    keys = ("name", "kind", "geometry", "box")

    @classmethod
    def parse(cls, t, where, ctx):
        check_keys(t, cls.keys, where)
        return cls(name(required(t, "name", where), f"{where}.name"), region_from(t, where, ctx.solids, needed=False))

    def measure(self, s: Sample) -> dict[str, float]:
        nan = {"gradient_error_pct": float("nan"), "scatter_pct": float("nan")}
        inner = s.inside(self.region, s.fluid & ~s.dirichlet)
        surface = s.inside(self.region, s.fluid & s.dirichlet)
        if inner.sum() < 3 or not surface.any() or s.g <= 0.0:
            return nan
        height = s.pos @ s.up
        depth = float(height[surface].mean()) + 0.5 * s.l0 - height[inner]
        p = s.p[inner]
        slope = float(np.polyfit(depth, p, 1)[0])
        rg = s.rho * s.g
        deepest = float(depth.max())
        if deepest <= 0.0:
            return nan
        return {"gradient_error_pct": abs(slope / rg - 1.0) * 100.0,
                "scatter_pct": float(np.sqrt(np.mean((p - rg * depth) ** 2)) / (rg * deepest) * 100.0)}

    def summary(self, t, series, window) -> dict[str, float]:
        return {k: _window_mean(series[k], window) for k in ("gradient_error_pct", "scatter_pct")}


ZONES: dict[str, type] = {"volume": VolumeZone, "flux": FluxZone, "depth": DepthZone,
                          "surface_tilt": SurfaceTiltZone, "hydrostatic": HydrostaticZone}
"""Zone kind -> zone class (parse, start, and measure/summary on its meter)."""

from .film_zone import WallFilmZone  # noqa: E402  (imports this module's Sample and helpers)

from .axial_zone import AxialZone  # noqa: E402

ZONES["wall_film"] = WallFilmZone
ZONES["axial"] = AxialZone

from .ingress_zone import PenetrationZone  # noqa: E402

ZONES["penetration"] = PenetrationZone
