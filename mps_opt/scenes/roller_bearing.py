"""The `roller_bearing` scene: oil inside a turning roller, set by its non-dimensional numbers.

Geometry, oil and zones are data: `mps_opt/data/scenes/roller_bearing_2d.toml` (dim 2, a section normal to the
axis) and `roller_bearing_3d.toml` (dim 3, the inclined roller bore around its fixed shaft). This scene reads the
file of its dimension and sets from its parameters: the rotation omega from the rotational Froude number Fr_R =
omega^2 R / g (wall acceleration over gravity; not the rotating container's scene.froude), the oil's viscosity nu
= omega R^2 / Re when scene.reynolds is given (else the file's oil), the oil at rest from scene.fill and the end
time from scene.revolutions. In 3D also gravity from the axis angle theta (+z up the slope), the sense of
rotation and the weir (none, annular ring ribs, or a spiral rib on the bore; docs/bearing.md). Start: `rest` spins
the roller up over `spin_up` revolutions (cosine ramp) from a pool at rest; `rigid` puts the roller and the pool
in rigid rotation at t = 0. Lubrication theory for the film: mps_opt.lubrication."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..kernel.params import ConfigError, param
from . import register_scene
from .base import SceneSetup
from .file_schema import Rotation, load_scene_file
from .scene_file import build_scene

SECTION_FILE = "roller_bearing_2d"
ROLLER_FILE = "roller_bearing_3d"
FILES = {2: SECTION_FILE, 3: ROLLER_FILE}
WEIRS = ("none", "annular", "spiral")
DIM_DEFAULTS = {2: {"fill": 0.15, "revolutions": 10.0, "start": "rest", "dh": 0.025},
                3: {"fill": 0.3, "revolutions": 5.0, "start": "rigid", "dh": 0.0625}}
"""What an unset scene parameter becomes in each dimension (the 3D run is the costly one: 5 revolutions from rigid
rotation at R/l0 = 16)."""


def pool_level(radius: float, fill: float) -> float:
    """Height (m, from the centre) of the free surface of a pool at rest filling `fill` of a disc of radius R: the
    circular segment of depth y = R + level has area R^2 acos((R - y)/R) - (R - y) sqrt(2 R y - y^2)."""
    from scipy.optimize import brentq

    def segment(y):
        return radius**2 * math.acos((radius - y) / radius) - (radius - y) * math.sqrt(max(2 * radius * y - y * y, 0.0))

    target = fill * math.pi * radius**2
    return brentq(lambda y: segment(y) - target, 0.0, 2.0 * radius, xtol=1e-14) - radius


def free_heights(sf, l0: float, kernel) -> np.ndarray:
    """Heights (m along up, sorted) of the lattice points free to hold oil: the first fluid block's region outside
    every body (weirs included)."""
    from .scene_particles import body_particles

    oil = sf.fluids[0]
    whole = dataclasses.replace(sf, fluids=(dataclasses.replace(oil, level=None, rotation=None),))
    parts = body_particles(whole, l0, kernel)
    return np.sort(parts.pos[parts.ptype == 0] @ sf.up)


def lattice_level(heights: np.ndarray, count: int, l0: float) -> float:
    """Level (m along up) with `count` of the free lattice points at `heights` (sorted) below it: the discrete
    fill of the particles actually built."""
    if count >= heights.size:
        return float(heights[-1]) + l0
    return float(0.5 * (heights[count - 1] + heights[count])) if count > 0 else float(heights[0]) - l0


@dataclass(frozen=True)
class RollerBearingParams:
    """Non-dimensional case of the oil in a turning roller; unset values take DIM_DEFAULTS of the dimension."""

    dim: int = param(2, choices=(2, 3), doc="2: section normal to the axis; 3: the inclined roller with its shaft")
    froude_r: float = param(1.0, lo=0.0, hi=100.0, doc="Fr_R = omega^2 R / g (0 = at rest)")
    reynolds: float | None = param(None, lo=0.0, hi=1e5, lo_open=True, optional=True,
                                   doc="Re = omega R^2 / nu; unset = the file's oil (ISO VG 320 at 20 degC)")
    fill: float | None = param(None, lo=0.0, hi=0.9, lo_open=True, optional=True,
                               doc="oil's share of the bore's area (2D) or of the annulus' volume without "
                                   "weir (3D: the same oil charge whatever the weir); unset: 0.15 (2D), 0.3 (3D)")
    revolutions: float | None = param(None, lo=0.0, hi=1e4, lo_open=True, optional=True,
                                      doc="run length in roller revolutions; unset: 10 (2D), 5 (3D)")
    start: str | None = param(None, choices=("rest", "rigid"), optional=True,
                              doc="rest (spin up from a pool at rest) or rigid (all in rigid rotation at t = 0); "
                                  "unset: rest (2D), rigid (3D)")
    spin_up: float = param(1.0, lo=0.0, hi=1e3, doc="revolutions of the cosine spin-up of start = rest")
    dh: float | None = param(None, lo=0.002, hi=0.2, optional=True, doc="l0 / R; unset: 1/40 (2D), 1/16 (3D)")
    rest_time: float = param(1.0, lo=0.0, hi=1e3, lo_open=True, unit="s", doc="run length when froude_r = 0")
    theta_deg: float = param(15.0, lo=0.0, hi=90.0, unit="deg", doc="3D: axis angle to the horizontal")
    reverse: bool = param(False, choices=(True, False), doc="3D: turn clockwise seen from the upper end (+z) instead of anticlockwise")
    weir: str = param("none", choices=WEIRS, doc="3D: none, annular (two ring ribs) or spiral (a helical rib)")
    weir_height: float = param(0.25, lo=0.0, hi=0.9, lo_open=True, doc="3D: rib height / R (radial, inward)")
    weir_width: float = param(0.1875, lo=0.0, hi=0.5, lo_open=True, doc="3D: rib width / R (axial)")
    ring_station: float = param(0.3, lo=0.0, hi=0.5, hi_open=True,
                                doc="3D annular: the ribs stand at z = +-ring_station L (the bearings' inner edges)")
    pitch: float = param(0.5, lo=0.05, hi=10.0, doc="3D spiral: axial advance per turn / R")
    handedness: str = param("left", choices=("left", "right"),
                            doc="3D spiral: left pumps up the slope when the roller turns anticlockwise seen "
                                "from +z (reverse = false), right pumps down")


def geometry(sf) -> dict:
    """R, L and the shaft radius (m) of a roller_bearing file (bore = length, the oil block's cylinder, body 2)."""
    out = {"radius": sf.length}
    if sf.dim == 3:
        out.update(length=float(sf.fluids[0].region.length), shaft_radius=float(sf.bodies[1].solid.radius))
    return out


def weir_solids(p: RollerBearingParams, geo: dict) -> tuple:
    """The weir's ribs on the bore (geometry.solids), turning with the roller."""
    from ..geometry.solids import HelicalRib, RingRib

    R, L = geo["radius"], geo["length"]
    h, w = p.weir_height * R, p.weir_width * R
    if p.weir == "annular":
        return tuple(RingRib(origin=(0.0, 0.0, s * p.ring_station * L), axis=(0.0, 0.0, 1.0), radius=R, height=h,
                             width=w) for s in (-1.0, 1.0))
    if p.weir == "spiral":
        return (HelicalRib(origin=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=R, pitch=p.pitch * R, height=h,
                           width=w, handedness=p.handedness, length=L),)
    return ()


class RollerBearingScene:
    name = "roller_bearing"
    Params = RollerBearingParams
    warmup: dict = {"scene.dh": 0.1, "scene.froude_r": 1.0, "scene.revolutions": 0.05}
    defaults: dict = {"run.courant": 0.2}

    @staticmethod
    def file(dim: int = 2):
        return load_scene_file(FILES[dim])

    @staticmethod
    def omega(cfg) -> float:
        """omega (rad/s, >= 0) from Fr_R and the bore radius."""
        sf = RollerBearingScene.file(cfg.scene.dim)
        return math.sqrt(cfg.scene.froude_r * cfg.fluid.gravity / sf.length)

    def derived_defaults(self, cfg) -> dict:
        """The file's oil and gravity; nu from Re when scene.reynolds is set; unset parameters by dimension."""
        sf = self.file(cfg.scene.dim)
        out = {"fluid.gravity": sf.g, **{f"fluid.{k}": v for k, v in sf.fluid_properties.items()}}
        out.update({f"scene.{k}": v for k, v in DIM_DEFAULTS[cfg.scene.dim].items()
                    if getattr(cfg.scene, k) is None})
        if cfg.scene.reynolds is not None:
            w = self.omega(cfg)
            if w <= 0.0:
                raise ConfigError("scene.reynolds needs a turning roller: scene.froude_r > 0")
            out["fluid.nu"] = w * sf.length**2 / cfg.scene.reynolds
        return out

    def end_time(self, cfg) -> float:
        w = self.omega(cfg)
        return cfg.scene.revolutions * 2.0 * math.pi / w if w > 0.0 else cfg.scene.rest_time

    def check(self, cfg) -> None:
        """3D-only settings refused in 2D; the ribs must leave a gap to the shaft and the spiral's turns apart."""
        p = cfg.scene
        if p.dim == 2:
            defaults = {f.name: f.default for f in dataclasses.fields(RollerBearingParams)}
            for key in ("weir", "reverse", "theta_deg"):
                if getattr(p, key) != defaults[key]:
                    raise ConfigError(f"scene.{key} = {getattr(p, key)!r}: a 3D setting; the 2D section has no "
                                      f"axis, weir or sense of rotation (set scene.dim = 3)")
            return
        geo = geometry(self.file(3))
        gap = geo["radius"] - geo["shaft_radius"]
        l0 = p.dh * geo["radius"]
        if p.weir != "none" and p.weir_height * geo["radius"] > gap - 2.0 * l0:
            raise ConfigError(f"scene.weir_height = {p.weir_height!r}: the rib must stop 2 l0 short of the shaft; "
                              f"allowed in (0, {(gap - 2.0 * l0) / geo['radius']:.4g}] at dh = {p.dh:g}")
        if p.weir == "spiral" and p.weir_width >= p.pitch:
            raise ConfigError(f"scene.weir_width = {p.weir_width!r}: turns would merge at pitch {p.pitch:g}; "
                              f"allowed in (0, {p.pitch:g})")
        if p.weir != "none" and p.weir_width * geo["radius"] < 2.0 * l0:
            raise ConfigError(f"scene.weir_width = {p.weir_width!r}: a rib needs 2 particles across; allowed "
                              f">= {2.0 * p.dh:.4g} at dh = {p.dh:g}")

    def case(self, cfg) -> dict:
        """The non-dimensional numbers and the rimming-flow limits of this run (for the record's info)."""
        from ..lubrication import max_film_area, rimming_q_max

        sf = self.file(cfg.scene.dim)
        R, w, nu, g = sf.length, self.omega(cfg), cfg.fluid.nu, cfg.fluid.gravity
        out = {"radius_m": R, "omega_rad_s": w, "froude_r": cfg.scene.froude_r, "fill": cfg.scene.fill,
               "nu_m2_s": nu, "reynolds": w * R * R / nu if w > 0 else 0.0}
        if cfg.scene.dim == 3:
            geo = geometry(sf)
            th = math.radians(cfg.scene.theta_deg)
            out.update(length_m=geo["length"], shaft_radius_m=geo["shaft_radius"], theta_deg=cfg.scene.theta_deg,
                       cos_theta_over_froude_r=math.cos(th) / cfg.scene.froude_r if w > 0 else float("inf"),
                       weir=cfg.scene.weir, sense=-1.0 if cfg.scene.reverse else 1.0)
        if w > 0:
            out.update(q_max_m2_s=rimming_q_max(w, R, nu, g), max_film_fill=max_film_area(w, R, nu, g) / (math.pi * R * R))
        return out

    def build(self, cfg) -> SceneSetup:
        p = cfg.scene
        sf = self.file(p.dim)
        R = sf.length
        l0 = p.dh * R
        w = self.omega(cfg) * (-1.0 if p.reverse else 1.0)
        roller, oil = sf.bodies[0], sf.fluids[0]
        spin = p.spin_up * 2.0 * math.pi / abs(w) if w != 0.0 and p.start == "rest" else 0.0
        motion = dataclasses.replace(roller.motion, omega=w, ramp_time=spin) if w != 0.0 else None
        solid = roller.solid
        if p.dim == 3:
            from ..geometry.solids import Union

            th = math.radians(p.theta_deg)
            sf = dataclasses.replace(sf, gravity=(0.0, -sf.g * math.cos(th), -sf.g * math.sin(th)))
            ribs = weir_solids(p, geometry(sf))
            solid = Union(solid, *ribs) if ribs else solid
        rigid = Rotation(centre=roller.motion.centre, omega=w, axis=roller.motion.axis) \
            if w != 0.0 and p.start == "rigid" else None
        sf = dataclasses.replace(sf, bodies=(dataclasses.replace(roller, solid=solid, motion=motion),) + sf.bodies[1:],
                                 fluids=(dataclasses.replace(oil, rotation=rigid),) + sf.fluids[1:])
        if p.dim == 2:
            level = pool_level(R, p.fill)
        else:  # the same oil charge whatever the weir: fill x the plain annulus' lattice points
            heights = free_heights(sf, l0, cfg.kernel)
            plain = free_heights(dataclasses.replace(sf, bodies=(roller,) + sf.bodies[1:]), l0, cfg.kernel) \
                if solid is not roller.solid else heights
            level = lattice_level(heights, int(round(p.fill * plain.size)), l0)
        sf = dataclasses.replace(sf, fluids=(dataclasses.replace(sf.fluids[0], level=level),) + sf.fluids[1:])
        scene = build_scene(sf, cfg, l0, final_state=p.dim == 3)
        scene.info.update(self.case(cfg))
        scene.info["oil_level_m"] = level
        return scene


register_scene(RollerBearingScene())
