"""The `axial` zone: how the fluid is spread along an axis, and the inner radius of a ring it would form.

For the oil in a turning roller (docs/bearing.md): the fluid within `radius` (m) of the axis through `point`
along unit `axis`, between -length/2 and +length/2 (m) from the point, is binned along the axis into `bins`
slices of width dz = length / bins. Per sample: v_<k> (m^3, each slice's number-density volume), s_<k> (its
share of the fluid in the zone) and, for a ring of that volume lining the wall of radius R, its inner radius
ri_<k> = sqrt(R^2 - v_k / (pi dz)) (m; R when a slice is empty): the measure the fast-rotation ring check of
lubrication.ring_inner_radius compares with. 3D only."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernel.params import ConfigError
from .file_fields import check_keys, name, number, required, unit_vector, vector
from .zones import Sample, ZoneContext, _Stateless, _window_mean


def slice_centres(length: float, bins: int) -> np.ndarray:
    """Axial positions (m, from the zone's point, along its axis) of the slices' centres."""
    dz = length / bins
    return -0.5 * length + (np.arange(bins) + 0.5) * dz


def ring_radius(volumes: np.ndarray, radius: float, dz: float) -> np.ndarray:
    """Inner radius (m) of rings lining a wall of radius R (m) over slices dz (m) holding `volumes` (m^3)."""
    return np.sqrt(np.maximum(radius**2 - np.asarray(volumes, dtype=float) / (math.pi * dz), 0.0))


@dataclass(frozen=True)
class AxialZone(_Stateless):
    """Fluid volume by slice along an axis (module docstring)."""

    name: str
    point: tuple
    axis: tuple
    radius: float
    length: float
    bins: int = 10
    keys = ("name", "kind", "point", "axis", "radius", "length", "bins")

    @classmethod
    def parse(cls, t, where, ctx: ZoneContext) -> "AxialZone":
        check_keys(t, cls.keys, where)
        if ctx.dim != 3:
            raise ConfigError(f"{where}: an axial zone is for 3D scenes (domain.dim = 3)")
        bins = t.get("bins", 10)
        if not isinstance(bins, int) or isinstance(bins, bool) or not 2 <= bins <= 1000:
            raise ConfigError(f"{where}.bins = {bins!r}: allowed an integer in [2, 1000]")
        return cls(name(required(t, "name", where), f"{where}.name"),
                   vector(required(t, "point", where), f"{where}.point", 3),
                   unit_vector(required(t, "axis", where), f"{where}.axis", 3),
                   number(required(t, "radius", where), f"{where}.radius", 0.0, None, lo_open=True, unit="m"),
                   number(required(t, "length", where), f"{where}.length", 0.0, None, lo_open=True, unit="m"),
                   bins)

    def slice_volumes(self, pos: np.ndarray, volumes: np.ndarray) -> np.ndarray:
        """Volume (m^3) per slice of the particles at `pos` carrying `volumes`."""
        ax = np.asarray(self.axis)
        x = pos - np.asarray(self.point)
        along = x @ ax
        r2 = np.maximum((x**2).sum(axis=1) - along**2, 0.0)
        keep = (r2 <= self.radius**2) & (np.abs(along) <= 0.5 * self.length)
        k = np.minimum(((along[keep] + 0.5 * self.length) / self.length * self.bins).astype(int), self.bins - 1)
        return np.bincount(k, weights=volumes[keep], minlength=self.bins)

    def measure(self, s: Sample) -> dict[str, float]:
        v = self.slice_volumes(s.pos[s.fluid], s.volumes[s.fluid])
        total = float(v.sum())
        share = v / total if total > 0.0 else np.full(self.bins, np.nan)
        ri = ring_radius(v, self.radius, self.length / self.bins)
        out = {f"v_{i:03d}": float(x) for i, x in enumerate(v)}
        out.update({f"s_{i:03d}": float(x) for i, x in enumerate(share)})
        out.update({f"ri_{i:03d}": float(x) for i, x in enumerate(ri)})
        return out

    def summary(self, t, series, window) -> dict[str, float]:
        """Window means of every slice's volume, share and ring radius."""
        return {k: _window_mean(v, window) for k, v in series.items()}
