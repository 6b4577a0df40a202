"""The `penetration` zone: how far the fluid has advanced along a path, e.g. mud into a seal gap (docs/seal.md).

Per sample: `depth` (m), the farthest fluid-particle centre along the unit `direction` from the start `point`,
among the fluid particles inside `region` (everywhere when unset), plus l0/2 (the surface convention of
mps_opt.metrics, as the `depth` zone); 0 when no fluid particle of the region lies beyond -l0/2 (the front has not
entered). It is a maximum, so one particle ahead of the rest is the front: a splash or a particle creeping along a
wall counts, which is what a seal must keep out.

Metrics: depth (window mean), depth_final, depth_max (over the whole run), steady_time_s (the earliest sample
time after which the depth stays within l0 of its final value; scenes.ingress_metrics.steady_since) and rate
(m/s: least-squares slope of the depth over the measuring window; 0 for a front that has stopped)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.solids import Solid
from .file_fields import check_keys, name, required, unit_vector, vector
from .ingress_metrics import slope, steady_since
from .solid_tables import region_from
from .zones import Sample, ZoneContext, _window_mean


@dataclass(frozen=True)
class PenetrationZone:
    """Farthest fluid particle along `direction` from `point` within `region` (module docstring)."""

    name: str
    point: tuple
    direction: tuple
    region: Solid | None = None
    keys = ("name", "kind", "point", "direction", "geometry", "box")

    @classmethod
    def parse(cls, t, where, ctx: ZoneContext) -> "PenetrationZone":
        check_keys(t, cls.keys, where)
        return cls(name(required(t, "name", where), f"{where}.name"),
                   vector(required(t, "point", where), f"{where}.point", ctx.dim),
                   unit_vector(required(t, "direction", where), f"{where}.direction", ctx.dim),
                   region_from(t, where, ctx.solids, needed=False))

    def depth(self, pos: np.ndarray, l0: float) -> float:
        """Penetration (m) of the fluid particles at `pos` (already restricted to the region)."""
        along = (pos - np.asarray(self.point)) @ np.asarray(self.direction)
        ahead = along > -0.5 * l0
        return float(along[ahead].max() + 0.5 * l0) if ahead.any() else 0.0

    def start(self):
        return _PenetrationMeter(self)


class _PenetrationMeter:
    """Keeps l0 from the samples for the steady-time tolerance."""

    def __init__(self, zone: PenetrationZone):
        self.z = zone
        self.l0 = float("nan")

    def measure(self, s: Sample) -> dict[str, float]:
        self.l0 = s.l0
        return {"depth": self.z.depth(s.pos[s.inside(self.z.region, s.fluid)], s.l0)}

    def summary(self, t, series, window) -> dict[str, float]:
        d = series["depth"]
        return {"depth": _window_mean(d, window), "depth_final": float(d[-1]), "depth_max": float(np.max(d)),
                "steady_time_s": steady_since(t, d, self.l0), "rate": slope(t[window], d[window])}
