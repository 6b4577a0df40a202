"""The `seal_gap` scene: muddy water entering the seal gap of a crawler's lower roller (docs/seal.md).

The screening model is the 2D meridional section (x along the roller axis, y up = radially inward at the seal's lowest
point) of the gap between the static collar and the turning roller: a bath of mud outside, the gap of width w and length
L, an empty, vented bearing cavity inside. Geometry, mud and zones are data: `mps_opt/data/scenes/seal_gap_2d.toml` is
the default design; this scene reads it and re-lays the gap (width, length, labyrinth of steps or grooves,
scenes.seal_geometry) and the bath level from its parameters. The mud is the fluid section (fluid.rho, fluid.nu = mu_p /
rho, fluid.yield_stress of the regularised Bingham law with the implicit viscous step; defaults from the file);
scene.static_ratio sets the yield stress from the static criterion instead.

What rotation means here: the roller turns about the x axis, out of this plane, so its wall velocity in the plane is
zero. With the roller turning (omega > 0) the section is by default the 2.5D section (scene.swirl unset = on;
scenes.seal_swirl), which carries the mud's circumferential velocity, the swirl the roller drags along, and its shear,
which yields a Bingham mud in the gap. scene.swirl = false gives the plain section, whose roller stands whatever
omega says (the swirl dropped; it then enters only through the optional centrifugal stand-in scene.swirl_force). The
record's info (case()) gives the rim speed, the Reynolds and Froude numbers and the Bingham number
Bn = tau_y w / (mu_p U), and says whether the model carries the swirl (swirl_carried).

scene.dim = 3 is the check of that section: the same section extruded into a slab periodic along the circumference, the
roller's surfaces sliding at the rim speed (scenes.seal_slab), so the swirl and its shear are carried. Metrics: the
file's zones (entrance and cavity_inlet flux, front penetration, cavity volume, bath and cavity levels) and the
steady-state ingress metrics of scenes.ingress_metrics; each snapshot carries every particle's start_position and
start_region (0 bath, 1 gap, 2 cavity, -1 wall)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..kernel.params import ConfigError, param
from ..kernel.particles import FLUID
from . import register_scene
from .base import SceneSetup
from .file_schema import load_scene_file
from .ingress_metrics import STEADY_SPAN, IngressRule, IngressSampler, SteadyStop
from .ingress_zone import PenetrationZone
from .scene_file import LATTICE_PER_PARTICLE, build_scene
from .seal_geometry import LABYRINTHS, SealLayout, layout_from_file
from .seal_slab import min_layers, slab_scene
from .seal_swirl import swirl_section

SECTION_FILE = "seal_gap_2d"
YIELD_RHEOLOGIES = ("bingham", "herschel_bulkley")


@dataclass(frozen=True)
class SealGapParams:
    """One design and operating point of the seal gap; unset sizes are the file's (docs/seal.md)."""

    dim: int = param(2, choices=(2, 3), doc="2: the meridional section (x axial, y up); 3: the check, that section "
                                            "extruded into a slab periodic along the circumference with the roller "
                                            "sliding at its rim speed (scenes.seal_slab)")
    dh: float | None = param(None, lo=0.02, hi=0.25, optional=True,
                             doc="l0 / w; unset = the file's 1/8 (8 particles across the gap; above 1/8 for quick "
                                 "looks only)")
    gap_width: float | None = param(None, lo=5e-4, hi=0.02, optional=True, unit="m",
                                    doc="gap width w; unset = the file's 3 mm")
    gap_length: float | None = param(None, lo=1e-3, hi=0.1, optional=True, unit="m",
                                     doc="gap length L along the axis; unset = the file's 15 mm")
    head: float | None = param(None, lo=-0.05, hi=0.1, optional=True, unit="m",
                               doc="bath level above the gap's centre line (negative: the gap stands above the "
                                   "bath); unset = the file's 20 mm")
    labyrinth: str = param("none", choices=LABYRINTHS,
                           doc="none, steps (the path rises towards the axis at each step) or grooves (square "
                               "grooves in the collar over the gap)")
    labyrinth_count: int = param(2, lo=1, hi=10, doc="number of steps or grooves")
    labyrinth_depth: float = param(0.0015, lo=0.0, hi=0.02, lo_open=True, unit="m",
                                   doc="steps: radial rise of each step; grooves: depth and width of each groove")
    omega: float = param(11.0, lo=0.0, hi=1000.0, unit="rad/s",
                         doc="roller speed (11 rad/s: 4 km/h on a 0.1 m tread radius); 0 = a standing roller; "
                             "in 2D carried by the 2.5D section (scene.swirl), on the plain section only through "
                             "swirl_force and the reported numbers")
    gap_radius: float = param(0.07, lo=0.005, hi=2.0, unit="m", doc="radius of the gap's centre line from the axis")
    swirl_force: bool = param(False, choices=(True, False),
                              doc="add the centrifugal acceleration (omega/2)^2 r, radially outward (-y), on the "
                                  "fluid in the gap strip 0 <= x <= L (its swirl at the mean of the walls' speeds)")
    static_ratio: float | None = param(None, lo=0.0, hi=1e3, lo_open=True, optional=True,
                                       doc="S = rho g (head - rise) w / (2 tau_y L_path): sets fluid.yield_stress; "
                                           "unset = fluid.yield_stress")
    revolutions: float = param(7.0, lo=0.0, hi=1e4, lo_open=True,
                               doc="run length in roller revolutions (the source's 7: 4.0 s at 11 rad/s); with the "
                                   "roller standing (omega = 0) the file's end time, 1 s")
    steady_window: float = param(0.1, lo=0.01, hi=0.5, doc="window T of the steady-state rule, share of the run")
    stop_when_steady: bool = param(True, choices=(True, False),
                                   doc="end the run once the ingress has been steady (scenes.ingress_metrics) for "
                                       "2 windows T, instead of running to the end time")
    swirl: bool | None = param(None, choices=(True, False), optional=True,
                               doc="2D: true = the 2.5D section, which also carries the mud's circumferential velocity "
                                   "(the swirl the roller drags along at omega R, its shear yielding a Bingham mud; "
                                   "scenes.seal_swirl); false = the plain section, a standing roller whatever omega "
                                   "says; unset = true when the roller turns (omega > 0) and swirl_force is off")
    swirl_curvature: bool = param(False, choices=(True, False),
                                  doc="2.5D section: also the curvature of the swirl about the roller axis (its "
                                      "centrifugal acceleration w^2/r away from the axis and r w kept as the mud "
                                      "moves radially; kernel.motion.SwirlSurface.axis); false: a flat gap, as the "
                                      "3D slab")
    slab_layers: int = param(11, lo=4, hi=64, doc="3D: the slab's length along the circumference in l0 (periodic; "
                                                  "at least 3 neighbour-list radii, 11 at the kernel defaults)")


def yield_stress_for(static_ratio: float, rho: float, g: float, layout: SealLayout) -> float:
    """tau_y (Pa) that puts the static criterion S = rho g (head - rise) w / (2 tau_y L_path) at `static_ratio`."""
    return rho * g * layout.exit_head * layout.gap_width / (2.0 * static_ratio * layout.path_length)


class SealGapScene:
    name = "seal_gap"
    Params = SealGapParams
    warmup: dict = {"scene.dh": 0.25}
    defaults: dict = {"source.beta": 0.64, "source.gamma": 0.15}
    """The Kondo-Koshizuka source at the dam break's (0.64, 0.15): at beta = gamma = 1 the jet into the gap
    blows up where it leaves the gap (measured: diverged at 0.05 s on the default design, Newtonian mud)."""

    @staticmethod
    def file():
        return load_scene_file(SECTION_FILE)

    @staticmethod
    def layout(cfg) -> SealLayout:
        """The design of cfg: the file's layout with the scene's sizes and labyrinth."""
        p = cfg.scene
        base = layout_from_file(SealGapScene.file())
        sizes = {k: getattr(p, k) for k in ("gap_width", "gap_length", "head") if getattr(p, k) is not None}
        return dataclasses.replace(base, **sizes, labyrinth=p.labyrinth,
                                   count=p.labyrinth_count if p.labyrinth != "none" else 0,
                                   depth=p.labyrinth_depth if p.labyrinth != "none" else 0.0)

    @staticmethod
    def spacing(cfg, layout: SealLayout) -> float:
        """l0 (m): dh x w, or the file's l0 / w ratio times w when dh is unset."""
        sf = SealGapScene.file()
        dh = cfg.scene.dh if cfg.scene.dh is not None else sf.l0 / sf.length
        return dh * layout.gap_width

    def derived_defaults(self, cfg) -> dict:
        """The file's mud, gravity and run settings (not its end time: end_time() gives it); the yield stress from
        scene.static_ratio when set."""
        sf = self.file()
        out = {"fluid.gravity": sf.g, **{f"fluid.{k}": v for k, v in sf.fluid_properties.items()},
               **{f"run.{k}": v for k, v in sf.run_defaults.items() if k != "end_time"}}
        if cfg.scene.static_ratio is not None and self.layout(cfg).exit_head > 0.0:  # else check() refuses it
            rho = out.get("fluid.rho", cfg.fluid.rho)
            out["fluid.yield_stress"] = yield_stress_for(cfg.scene.static_ratio, rho, sf.g, self.layout(cfg))
        return out

    def end_time(self, cfg) -> float:
        if cfg.scene.omega > 0.0:
            return cfg.scene.revolutions * 2.0 * math.pi / cfg.scene.omega
        return float(self.file().run_defaults.get("end_time", 1.0))

    def check(self, cfg) -> None:
        p, f = cfg.scene, cfg.fluid
        if p.dim == 3:
            self._check_slab(cfg)
        if section_swirl(p):
            self._check_swirl(cfg)
        elif p.swirl_curvature:
            raise ConfigError("scene.swirl_curvature = true without the 2.5D section: it curves the swirl the section "
                              "carries; allowed with scene.dim = 2 and scene.swirl true (or unset with scene.omega "
                              "> 0), else false")
        layout = self.layout(cfg)
        l0 = self.spacing(cfg, layout)
        layout.check(l0, {"head": "scene.head", "depth": "scene.labyrinth_depth", "count": "scene.labyrinth_count"})
        if p.static_ratio is not None:
            if f.rheology not in YIELD_RHEOLOGIES:
                raise ConfigError(f"scene.static_ratio needs a yield-stress mud: fluid.rheology = {f.rheology!r}; "
                                  f"allowed {', '.join(YIELD_RHEOLOGIES)}")
            if layout.exit_head <= 0.0:
                raise ConfigError(f"scene.static_ratio: the bath level stands {layout.exit_head:.3g} m over the gap's "
                                  "exit, no head to balance; give fluid.yield_stress instead")
            want = yield_stress_for(p.static_ratio, f.rho, f.gravity, layout)
            if not math.isclose(f.yield_stress, want, rel_tol=1e-9):
                raise ConfigError(f"scene.static_ratio = {p.static_ratio!r} asks fluid.yield_stress = {want:.6g} Pa, "
                                  f"but fluid.yield_stress = {f.yield_stress!r} is given; give one of them")
        lo, hi = layout.domain(l0)
        cells = math.prod(int(math.floor((b - a) / l0 + 1e-9)) + 1 for a, b in zip(lo, hi))
        cells *= p.slab_layers if p.dim == 3 else 1
        cap = LATTICE_PER_PARTICLE * cfg.run.max_particles
        if cells > cap:
            raise ConfigError(f"scene.dh = {p.dh!r}: {cells:.3g} lattice points, more than {LATTICE_PER_PARTICLE} x "
                              f"run.max_particles = {cap:.3g}; use a coarser spacing or raise run.max_particles")

    @staticmethod
    def _check_slab(cfg) -> None:
        """The 3D slab's own limits (scenes.seal_slab): no stand-in swirl force, a long enough period."""
        p, k = cfg.scene, cfg.kernel
        _carries_swirl(p, "scene.dim = 3")
        need = min_layers(max(k.re_number_density, k.re_gradient, k.re_laplacian) + k.skin)
        if p.slab_layers < need:
            raise ConfigError(f"scene.slab_layers = {p.slab_layers}: the periodic slab needs at least {need} l0 "
                              "(3 neighbour-list radii) at these kernel radii and skin; allowed "
                              f"{need} <= scene.slab_layers <= 64")

    @staticmethod
    def _check_swirl(cfg) -> None:
        """The 2.5D section's limits (scenes.seal_swirl): 2D, no stand-in force, the implicit step."""
        p = cfg.scene
        if p.dim != 2:
            raise ConfigError("scene.swirl = true with scene.dim = 3: the slab carries the swirl itself; allowed "
                              "scene.swirl = false or unset in 3D")
        _carries_swirl(p, "scene.swirl = true")
        if cfg.fluid.viscosity_scheme != "implicit":
            given = "scene.swirl = true" if p.swirl else f"scene.omega = {p.omega:g} (scene.swirl unset: 2.5D section)"
            raise ConfigError(f"{given} with fluid.viscosity_scheme = {cfg.fluid.viscosity_scheme!r}: the swirl is "
                              "diffused by the implicit viscous step; allowed 'implicit' (or scene.swirl = false: a "
                              "standing roller's section)")

    def case(self, cfg) -> dict:
        """The design's sizes and non-dimensional numbers (for the record's info; docs/seal.md)."""
        p, f = cfg.scene, cfg.fluid
        lay = self.layout(cfg)
        l0 = self.spacing(cfg, lay)
        w, Lp, g, rho, nu, ty = lay.gap_width, lay.path_length, f.gravity, f.rho, f.nu, f.yield_stress
        mu = rho * nu
        U = p.omega * p.gap_radius
        inf = float("inf")
        drive = rho * g * lay.exit_head
        k = 1.0 / lay.bath_width + 1.0 / lay.cavity_width
        return {"gap_width_m": w, "gap_length_m": lay.gap_length, "path_length_m": Lp, "head_m": lay.head,
                "exit_head_m": lay.exit_head, "labyrinth": lay.labyrinth, "labyrinth_count": lay.count,
                "labyrinth_depth_m": lay.depth, "l0": l0, "gap_over_l0": w / l0, "dh": l0 / w,
                "rim_speed_m_s": U, "reynolds_rim": U * w / nu if nu > 0 else inf,
                "froude_rim": U * U / (g * p.gap_radius),
                "bingham": ty * w / (mu * U) if U > 0 and mu > 0 else inf,
                "static_ratio": drive * w / (2.0 * ty * Lp) if ty > 0 else inf,
                "static_stop_m": drive * w / (2.0 * ty) if ty > 0 else inf,
                "yield_stress_pa": ty, "plastic_viscosity_pa_s": mu,
                "poiseuille_q_m2_s": w**3 * g * lay.exit_head / (12.0 * nu * Lp) if nu > 0 else inf,
                "fill_time_s": 12.0 * nu * Lp / (g * w**3 * k),
                "swirl_accel_m_s2": (0.5 * p.omega) ** 2 * p.gap_radius, "swirl_force": p.swirl_force,
                "swirl_carried": section_swirl(p) or p.dim == 3}

    def scene_file(self, cfg):
        """(SceneFile, SealLayout, l0 in m) of cfg's design: the shipped file with its bodies, bath, zones and
        domain re-laid from the layout."""
        sf = self.file()
        lay = self.layout(cfg)
        l0 = self.spacing(cfg, lay)
        collar, housing = sf.bodies[0], sf.bodies[1]
        lo, hi = lay.domain(l0)
        return dataclasses.replace(
            sf, l0=l0, lo=lo, hi=hi, length=lay.gap_width,
            bodies=(dataclasses.replace(collar, solid=lay.collar(l0)),
                    dataclasses.replace(housing, solid=lay.housing(l0))),
            fluids=(dataclasses.replace(sf.fluids[0], region=lay.bath(l0), level=lay.level),),
            zones=lay.zones(l0, PenetrationZone)), lay, l0

    def build(self, cfg) -> SceneSetup:
        p = cfg.scene
        sf, lay, l0 = self.scene_file(cfg)
        scene = build_scene(sf, cfg if p.dim == 2 else _as_section(cfg), l0)
        window = p.steady_window * cfg.run.end_time
        rule = IngressRule(front="front", cavity_inlet="cavity_inlet", window=window,
                           levels=(("bath_level", -lay.bath_depth), ("cavity_level", lay.rise)))
        scene.sampler = IngressSampler(scene.sampler, rule, l0, 2)
        if p.stop_when_steady:
            scene.stop = SteadyStop(scene.sampler, STEADY_SPAN * window)
        region = np.where(scene.ptype == FLUID, lay.region_ids(scene.pos), -1).astype(np.int8)
        scene.snapshot_fields = {"start_position": scene.pos.copy(), "start_region": region}
        if p.swirl_force and p.omega > 0.0:
            scene.body_force = SwirlForce(omega=0.5 * p.omega, axis_height=axis_height(lay, p),
                                          x0=0.0, x1=lay.gap_length)
        scene.info.update(self.case(cfg))
        scene.info["bath_level_m"] = lay.level
        if section_swirl(p):
            axis = axis_height(lay, p) if p.swirl_curvature else None
            scene = swirl_section(scene, lay, p.omega * p.gap_radius, axis)
        if p.dim == 3:
            from ..kernel.weights import lattice_constants  # numba: not at import (configs are checked without it)

            re = cfg.kernel.re_number_density * l0
            scene = slab_scene(scene, cfg, lay, l0, p.omega * p.gap_radius,
                               (re, lattice_constants(cfg.kernel.re_number_density, 3, l0).n0))
        return scene


def axis_height(layout: SealLayout, p) -> float:
    """Height (m) of the roller axis in the section's y: the gap's centre line (w/2 above its floor) plus its
    radius scene.gap_radius."""
    return 0.5 * layout.gap_width + p.gap_radius


def section_swirl(p) -> bool:
    """Whether the 2D section carries the swirl (the 2.5D section, scenes.seal_swirl): scene.swirl as given; unset,
    when the roller turns (omega > 0) and swirl_force, the stand-in for a section without the swirl, is off."""
    if p.swirl is not None:
        return bool(p.swirl)
    return p.dim == 2 and p.omega > 0.0 and not p.swirl_force


def _carries_swirl(p, model: str) -> None:
    """The limit the slab and the 2.5D section share: the stand-in swirl force is for a model that does not carry
    the swirl."""
    if p.swirl_force:
        raise ConfigError(f"scene.swirl_force = true with {model}: the model carries the swirl itself; allowed false")


def _as_section(cfg):
    """cfg with scene.dim = 2: the slab is built from the section's particles (scenes.seal_slab)."""
    return dataclasses.replace(cfg, scene=dataclasses.replace(cfg.scene, dim=2))


@dataclass(frozen=True)
class SwirlForce:
    """Centrifugal acceleration (m/s^2) of mud swirling at `omega` (rad/s) about the roller axis, which runs along x
    at height `axis_height` (m, above the section: the seal's lowest point): a = omega^2 r radially outward, i.e.
    -y with r = axis_height - y, on the particles with x0 <= x <= x1 (the gap strip), zero elsewhere. A stand-in for
    the swirl the 2D section cannot carry: in the axial gap it acts across the gap, along the path only in the
    steps' radial passages (docs/seal.md)."""

    omega: float
    axis_height: float
    x0: float
    x1: float

    def __call__(self, t, pos, vel, dt) -> np.ndarray:
        a = np.zeros_like(pos)
        inside = (pos[:, 0] >= self.x0) & (pos[:, 0] <= self.x1)
        a[inside, 1] = -self.omega**2 * (self.axis_height - pos[inside, 1])
        return a


register_scene(SealGapScene())
