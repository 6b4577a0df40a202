"""Geometry of the seal-gap section (docs/seal.md): the dimensions of a design -> solids, fluid block and zones.

The 2D meridional section through the lowest point of a roller seal, x along the roller axis (into the roller),
y up (radially inward there). The bath of mud fills x in [-B, 0] above its floor y = -D, up to its level
y = w/2 + head. The gap is the annular axial clearance between the static collar above it and the turning roller
below it: y in [0, w] over x in [0, L]; it opens into the bearing cavity x in [L, L + Bc] (empty and vented at the
top, its floor the roller). A labyrinth changes the gap's path:

* steps: the path rises by `depth` (towards the axis) at each of `count` steps, equally spaced: axial segments
  k = 0..count at heights y_k = k depth, joined by radial passages of width w, so the path is L + count depth long
  and the cavity's floor is count depth higher;
* grooves: `count` square grooves, `depth` deep and wide, cut into the collar's face over the gap, equally spaced.

The collar (first body) is the solid above the path inside x in [0, L]; the housing (second body) is the
complement of the whole fluid space (bath, path, cavity): the roller's faces, the bath's floor and outer wall and
the cavity's far wall, all static in this plane. The two overlap on the collar's faces, which the collar claims
(scenes.scene_particles). Boxes of one region overlap their neighbours, so no seam of a union passes through
the fluid. All lengths are m."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.solids import Box, Complement, Difference, Solid, Union
from ..kernel.params import ConfigError
from .zones import DepthZone, FluxZone, VolumeZone

LABYRINTHS = ("none", "steps", "grooves")


def box(lo, hi) -> Box:
    """The axis-aligned rectangle from corner lo to corner hi (m)."""
    return Box(origin=tuple(0.5 * (a + b) for a, b in zip(lo, hi)), size=tuple(b - a for a, b in zip(lo, hi)))


@dataclass(frozen=True)
class SealLayout:
    """One design of the seal-gap section (module docstring), lengths in m."""

    gap_width: float
    gap_length: float
    head: float
    bath_width: float
    bath_depth: float
    cavity_width: float
    freeboard: float
    labyrinth: str = "none"
    count: int = 0
    depth: float = 0.0

    # ------------------------------------------------------------------------------------------ derived sizes

    @property
    def level(self) -> float:
        """Height of the bath's free surface (m): w/2 + head."""
        return 0.5 * self.gap_width + self.head

    @property
    def steps(self) -> int:
        return self.count if self.labyrinth == "steps" else 0

    @property
    def rise(self) -> float:
        """Height of the path's last segment and of the cavity's floor (m): count x depth for steps, else 0."""
        return self.steps * self.depth

    @property
    def path_length(self) -> float:
        """Length of the path's centre line (m): L plus the radial passages of the steps."""
        return self.gap_length + self.rise

    @property
    def exit_head(self) -> float:
        """Bath level above the centre line of the gap's exit into the cavity (m): head - rise."""
        return self.head - self.rise

    @property
    def top(self) -> float:
        """The domain's top (m): freeboard above the bath level or the path's top, whichever is higher."""
        return max(self.level, self.rise + self.gap_width) + self.freeboard

    def pad(self, l0: float) -> float:
        """Depth of the 4 wall + dummy layers (m) at spacing l0."""
        return 4.0 * l0

    def solid_top(self, l0: float) -> float:
        """Height the walls' solids reach (m): above the domain by twice the wall depth, so no wall has a top face."""
        return self.top + 2.0 * self.pad(l0)

    def domain(self, l0: float) -> tuple[tuple, tuple]:
        """(lo, hi) of the lattice (m): the fluid space and its walls."""
        p = self.pad(l0)
        return (-self.bath_width - p, -self.bath_depth - p), (self.gap_length + self.cavity_width + p, self.top)

    def floor(self, x) -> np.ndarray:
        """Height (m) of the path's floor, the roller's face, at axial positions x (m): 0 along the first segment and
        below the bath, k depth from the k-th step's radial passage on (its far side, x_k + w), the cavity's floor
        (rise) past the last; 0 everywhere for a plain gap or grooves (cut in the collar, not the roller)."""
        x = np.asarray(x, dtype=float)
        if not self.steps:
            return np.zeros_like(x)
        passages = np.asarray(self.segments()[1:-1]) + self.gap_width
        return self.depth * np.searchsorted(passages, x, side="right").astype(float)

    def segments(self) -> list[float]:
        """x (m) of the ends of the path's segments: 0, x_1, ..., L (count + 1 segments for a labyrinth)."""
        n = self.count if self.labyrinth != "none" else 0
        return [self.gap_length * k / (n + 1) for k in range(n + 2)]

    # ------------------------------------------------------------------------------------------ checks

    def check(self, l0: float, keys: dict) -> None:
        """ConfigError naming the scene key (keys[field] -> 'scene.<key>') when the design cannot be built at l0."""
        w, L = self.gap_width, self.gap_length
        if self.level < -self.bath_depth + 2.0 * l0:
            lo = -self.bath_depth + 2.0 * l0 - 0.5 * w
            raise ConfigError(f"{keys['head']} = {self.head!r}: the bath level must stand 2 l0 above the bath floor "
                              f"y = {-self.bath_depth:g} m; allowed >= {lo:.4g} m")
        if self.labyrinth == "none":
            return
        if self.depth < 2.0 * l0 * (1.0 - 1e-9):
            raise ConfigError(f"{keys['depth']} = {self.depth!r}: a labyrinth feature needs 2 particles; allowed >= "
                              f"{2.0 * l0:.4g} m at l0 = {l0:.4g} m")
        land = L / (self.count + 1) - (w if self.labyrinth == "steps" else self.depth)
        if land < 2.0 * l0 * (1.0 - 1e-9):
            what = "axial segments between the steps' radial passages" if self.labyrinth == "steps" else \
                "lands between the grooves"
            raise ConfigError(f"{keys['count']} = {self.count!r}: the {what} would be {land:.3g} m, shorter than "
                              f"2 l0 = {2.0 * l0:.3g} m; use fewer or smaller features or a longer gap")

    # ------------------------------------------------------------------------------------------ solids

    def fluid_space(self, l0: float) -> list[Box]:
        """Overlapping boxes of bath, path (with grooves or steps) and cavity."""
        w, L, B, D, Bc = self.gap_width, self.gap_length, self.bath_width, self.bath_depth, self.cavity_width
        top, e = self.solid_top(l0), self.pad(l0)
        x = self.segments()
        n = self.steps
        path = []
        if n == 0:
            path.append(box((-e, 0.0), (L + e, w)))
        else:
            y = [k * self.depth for k in range(n + 1)]
            for k in range(n + 1):
                x0 = -e if k == 0 else x[k]
                x1 = L + e if k == n else x[k + 1] + w
                path.append(box((x0, y[k]), (x1, y[k] + w)))
                if k < n:  # the radial passage up to the next segment
                    path.append(box((x[k + 1], y[k]), (x[k + 1] + w, y[k + 1] + w)))
        path += self.grooves()
        return [box((-B, -D), (0.0, top)), *path, box((L, self.rise), (L + Bc, top))]

    def grooves(self) -> list[Box]:
        """The grooves' boxes (reaching w/2 down into the gap, so they overlap it)."""
        if self.labyrinth != "grooves":
            return []
        w, d = self.gap_width, self.depth
        return [box((c - 0.5 * d, 0.5 * w), (c + 0.5 * d, w + d)) for c in self.segments()[1:-1]]

    def collar(self, l0: float) -> Solid:
        """The static collar: the solid above the path inside x in [0, L]. Steps are cut from a box as a staircase
        of nested boxes (a Difference: its inside distance is exact, where a union of boxes would read too shallow
        along its inner seams and put wall particles there)."""
        w, L, top = self.gap_width, self.gap_length, self.solid_top(l0)
        plain = box((0.0, w), (L, top))
        if self.steps:
            e, low = self.pad(l0), -self.bath_depth - 2.0 * self.pad(l0)
            x = self.segments()
            cuts = [box((-e if k == 0 else x[k], low), (L + e, k * self.depth + w)) for k in range(self.steps + 1)]
            return Difference(box((0.0, low), (L, top)), *cuts)
        cuts = self.grooves()
        return Difference(plain, *cuts) if cuts else plain

    def housing(self, l0: float) -> Solid:
        """Everything outside the fluid space (module docstring)."""
        return Complement(Union(*self.fluid_space(l0)))

    def bath(self, l0: float) -> Box:
        """The fluid block's region: the bath (its level is self.level)."""
        return box((-self.bath_width, -self.bath_depth), (0.0, self.solid_top(l0)))

    def cavity(self, l0: float) -> Box:
        return box((self.gap_length, self.rise), (self.gap_length + self.cavity_width, self.solid_top(l0)))

    # ------------------------------------------------------------------------------------------ zones

    def zones(self, l0: float, front_zone) -> tuple:
        """entrance and cavity_inlet (flux through the gap's ends), front (penetration along the path, a
        scenes.ingress_zone.PenetrationZone given as `front_zone`, the class), cavity (volume), bath_level and
        cavity_level (depth over the floors at the middles)."""
        w, L = self.gap_width, self.gap_length
        lo, hi = self.domain(l0)
        half = 0.5 * w
        return (FluxZone("entrance", (0.0, half), (1.0, 0.0), half),
                FluxZone("cavity_inlet", (L, self.rise + half), (1.0, 0.0), half),
                front_zone("front", (0.0, half), (1.0, 0.0), box((0.0, lo[1]), (L, hi[1]))),
                VolumeZone("cavity", self.cavity(l0)),
                DepthZone("bath_level", (-0.5 * self.bath_width, -self.bath_depth), (0.0, 1.0), 2.0 * l0),
                DepthZone("cavity_level", (L + 0.5 * self.cavity_width, self.rise), (0.0, 1.0), 2.0 * l0))

    def region_ids(self, pos) -> np.ndarray:
        """0 bath (x < 0), 1 gap strip (0 <= x <= L), 2 cavity (x > L) for points `pos` (m)."""
        x = np.asarray(pos)[:, 0]
        return np.where(x < 0.0, 0, np.where(x <= self.gap_length, 1, 2)).astype(np.int8)


def layout_from_file(sf) -> SealLayout:
    """The default design of a seal-gap scene file (mps_opt/data/scenes/seal_gap_2d.toml): the collar (bodies[0],
    a Box from x = 0 to L above y = w), the bath (fluid[0], a box x in [-B, 0] from y = -D, with its level), the
    cavity (the `cavity` volume zone's box, from x = L, Bc wide) and the freeboard (domain top - level)."""
    def bad(what: str) -> ConfigError:
        return ConfigError(f"{sf.path.name}: not a seal-gap layout: {what} (docs/seal.md)")

    if sf.dim != 2:
        raise bad(f"domain.dim = {sf.dim}; the seal-gap section is 2D")
    collar = sf.bodies[0].solid if sf.bodies and sf.bodies[0].name == "collar" else None
    if not isinstance(collar, Box):
        raise bad("bodies[0] must be the collar, a Box")
    bath = sf.fluids[0]
    if not isinstance(bath.region, Box) or bath.level is None:
        raise bad("fluid[0] must be the bath, a box with a level")
    zones = {z.name: z for z in sf.zones}
    cavity = zones.get("cavity")
    if not isinstance(cavity, VolumeZone) or not isinstance(cavity.region, Box):
        raise bad("a volume zone 'cavity' with a box must give the cavity")
    (cx, cy), (sx, sy) = collar.origin, collar.size
    (bx, by), (bw, bh) = bath.region.origin, bath.region.size
    (vx, _), (vw, _) = cavity.region.origin, cavity.region.size
    w, L = cy - 0.5 * sy, sx
    if not (math.isclose(cx - 0.5 * sx, 0.0, abs_tol=1e-12) and math.isclose(bx + 0.5 * bw, 0.0, abs_tol=1e-12)
            and math.isclose(vx - 0.5 * vw, L, abs_tol=1e-12)):
        raise bad("the collar must start at x = 0, the bath end there and the cavity start at x = L")
    return SealLayout(gap_width=w, gap_length=L, head=bath.level - 0.5 * w, bath_width=bw,
                      bath_depth=-(by - 0.5 * bh), cavity_width=vw, freeboard=sf.hi[1] - bath.level)
