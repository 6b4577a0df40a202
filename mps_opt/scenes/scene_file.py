"""The `scene_file` scene: any scene described as data in a TOML file (scenes.file_schema, docs/scenes.md).

`scene.path` names the file (a path, or a shipped scene by name: tilted_tank, rotating_tube; unset = the shipped
scene of scene.dim); `scene.dh` optionally replaces the file's l0 by dh x domain.length, so a study can vary the
resolution like any scene's. The file's [fluid_properties], [run] and the length of its gravity vector become
config defaults (fluid.*, run.*, fluid.gravity): a key given on the command line or in a study still wins, and
fluid.gravity rescales the file's gravity vector, keeping its direction.

Particles, all on one lattice of spacing l0 over domain.box (geometry.walls): every body's wall and dummy layers
inside its solid (scenes.geometry.wall_layers, as the built-in tanks), fluid in each [[fluid]] region outside
every body and below its level along -g, with hydrostatic pressure along gravity as the PPE's first warm start
and at rest or in rigid rotation. A lattice point two bodies claim goes to the first listed (a warning when
their motions differ). Moving bodies turn by their own RigidMotion (kernel.motion.BodyMotions); gravity is the
file's vector (SceneSetup.gravity). Metrics: scenes.file_sampler."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..kernel.params import ConfigError, Spec, param
from ..kernel.particles import FLUID
from . import register_scene
from .base import SceneSetup
from .file_schema import SHIPPED_BY_DIM, SceneFile, load_scene_file, shipped_scenes

LATTICE_PER_PARTICLE = 20
"""The build classifies every lattice point of domain.box (~50-100 bytes each against 1.5-4 kB per particle of
a run, mps_opt.budget): a box of more than this x run.max_particles lattice points is refused at validation."""


@dataclass(frozen=True)
class TextSpec(Spec):
    """A free-text field (a file path): any non-empty string, or unset. Its `choices` holds one placeholder so
    that config parsing passes the text through unconverted (config._convert parses fields without choices as
    numbers); `check` accepts any non-empty string."""

    def describe(self) -> str:
        return (f"a scene file path (.toml) or a shipped scene name ({', '.join(shipped_scenes())})"
                + (" or unset" if self.optional else ""))

    def check(self, value) -> str | None:
        if value is None:
            return None if self.optional else "must be set"
        return None if isinstance(value, str) and value.strip() else "must be a non-empty text"


@dataclass(frozen=True)
class SceneFileParams:
    """Which scene file, and the resolution it runs at."""

    path: str | None = field(default=None, metadata={"spec": TextSpec(
        choices=("<path>",), optional=True,
        doc="scene file (relative to the working directory) or shipped scene name; unset = the shipped scene "
            "of scene.dim (2: tilted_tank, 3: rotating_tube)")})
    dim: int | None = param(None, choices=(2, 3), optional=True,
                            doc="the file's dimension (set from the file; a different value is refused)")
    dh: float | None = param(None, lo=0.0, hi=1.0, lo_open=True, optional=True,
                             doc="particle spacing / domain.length, instead of the file's domain.l0")


class SceneFileScene:
    name = "scene_file"
    Params = SceneFileParams
    warmup: dict = {}
    """Unset scene.path: the small shipped scene of scene.dim, what a sweep worker runs once to load the kernel."""
    defaults: dict = {}
    """The file's own defaults are derived from it (derived_defaults)."""
    default_end_time = 1.0
    """End time (s) when the file's [run] gives none."""

    @staticmethod
    def file(cfg) -> SceneFile:
        return load_scene_file(cfg.scene.path, cfg.scene.dim)

    @staticmethod
    def spacing(cfg, sf: SceneFile) -> float:
        """l0 (m): dh x domain.length when scene.dh is set, else domain.l0."""
        return cfg.scene.dh * sf.length if cfg.scene.dh is not None else sf.l0

    def derived_defaults(self, cfg) -> dict:
        """scene.dim, fluid.gravity (|g| of the file's vector) and the file's [fluid_properties] and [run]."""
        sf = self.file(cfg)
        return {"scene.dim": sf.dim, "fluid.gravity": sf.g, **{f"fluid.{k}": v for k, v in sf.fluid_properties.items()},
                **{f"run.{k}": v for k, v in sf.run_defaults.items()}}

    def end_time(self, cfg) -> float:
        return self.default_end_time

    def check(self, cfg) -> None:
        sf = self.file(cfg)
        s = cfg.scene
        if s.dim is not None and s.dim != sf.dim:
            hint = f" (unset scene.path: the shipped {SHIPPED_BY_DIM[s.dim]})" if s.path is not None else ""
            raise ConfigError(f"scene.dim = {s.dim}: the scene file {sf.path.name} is {sf.dim}D; leave scene.dim "
                              f"unset or give a {s.dim}D file{hint}")
        l0 = self.spacing(cfg, sf)
        key = f"scene.dh = {s.dh!r}" if s.dh is not None else f"{sf.path.name}: domain.l0 = {sf.l0!r}"
        cells = [int(math.floor((h - lo) / l0 + 1e-9)) + 1 for lo, h in zip(sf.lo, sf.hi)]
        if min(cells) < 8:
            raise ConfigError(f"{key}: {min(cells)} lattice points across domain.box; allowed a spacing of at most "
                              f"{min(h - lo for lo, h in zip(sf.lo, sf.hi)) / 7:g} m (8 points)")
        total = math.prod(cells)
        cap = LATTICE_PER_PARTICLE * cfg.run.max_particles
        if total > cap:
            raise ConfigError(f"{key}: {total:.3g} lattice points in domain.box, more than {LATTICE_PER_PARTICLE} x "
                              f"run.max_particles = {cap:.3g}; use a coarser spacing, a tighter box or raise "
                              "run.max_particles")

    def build(self, cfg) -> SceneSetup:
        sf = self.file(cfg)
        return build_scene(sf, cfg, self.spacing(cfg, sf))


def build_scene(sf: SceneFile, cfg, l0: float, final_state: bool = False) -> SceneSetup:
    """Particles, motions, sampler and scales of a parsed scene file at spacing l0 (m) under config cfg; also used
    by scenes that derive a SceneFile from their own parameters (scenes.roller_bearing). final_state: keep the last
    sample's fluid state in the record (file_sampler)."""
    from ..kernel.motion import BodyMotions
    from ..kernel.weights import lattice_constants
    from .file_sampler import SceneFileSampler
    from .scene_particles import body_particles

    k, rho = cfg.kernel, cfg.fluid.rho
    gravity = cfg.fluid.gravity * -sf.up
    parts = body_particles(sf, l0, k)
    pos, ptype = parts.pos, parts.ptype
    up = sf.up
    fluid = ptype == FLUID
    p0 = np.zeros(pos.shape[0])  # hydrostatic along gravity below each block's level (Pa)
    p0[fluid] = np.maximum(rho * cfg.fluid.gravity * (parts.level[fluid] - pos[fluid] @ up), 0.0)
    vel = parts.vel
    motions = [body.motion.motion(idx, pos[idx]) for body, idx in zip(sf.bodies, parts.body_index)
               if body.motion is not None and idx.size]
    walls = BodyMotions(tuple(motions)) if motions else None
    wall_speed = 0.0
    if walls is not None:
        vel[walls.index] = walls.at(0.0)[1]
        for body, idx in zip(sf.bodies, parts.body_index):
            if body.motion is not None and idx.size:
                arm = pos[idx] - np.asarray(body.motion.centre)
                if body.motion.axis is not None:  # 3D: the distance from the axis, not from the centre
                    arm = arm - np.outer(arm @ np.asarray(body.motion.axis), body.motion.axis)
                reach = np.sqrt((arm**2).sum(axis=1)).max()
                wall_speed = max(wall_speed, abs(body.motion.omega) * float(reach))
    fluid_speed = float(np.sqrt((vel[fluid] ** 2).sum(axis=1)).max()) if fluid.any() else 0.0
    u_ref = sf.u_ref or max(math.sqrt(cfg.fluid.gravity * sf.length), wall_speed, fluid_speed, 1e-6)
    end = cfg.run.end_time
    span = np.asarray(sf.hi) - np.asarray(sf.lo)
    margin = cfg.run.bbox_margin * span
    re = k.re_number_density * l0
    sampler = SceneFileSampler(sf.zones, l0=l0, dim=sf.dim, re=re, n0=lattice_constants(k.re_number_density,
                               sf.dim, l0).n0, up=up, g=cfg.fluid.gravity, rho=rho, u_ref=u_ref,
                               window_start=sf.window_start * end, final_state=final_state)
    info = {"l0": l0, "u_ref": u_ref, "scene_file": str(sf.path), "scene_file_sha256": sf.sha256,
            "gravity_m_s2": [float(x) for x in gravity], "window_start_s": sf.window_start * end,
            "body_particles": {b.name: int(i.size) for b, i in zip(sf.bodies, parts.body_index)},
            "fluid_particles_by_block": {f.name: int(n) for f, n in zip(sf.fluids, parts.fluid_counts)}}
    if parts.warnings:
        info["warning"] = "; ".join(parts.warnings)
    return SceneSetup(pos=pos, vel=vel, ptype=ptype, p0=p0, l0=l0, u_ref=u_ref, length=sf.length,
                      bbox_lo=np.asarray(sf.lo) - margin, bbox_hi=np.asarray(sf.hi) + margin, end_time=end,
                      sample_interval=cfg.run.sample_interval or end / 100.0, sampler=sampler, info=info,
                      walls=walls, gravity=np.asarray(gravity, dtype=np.float64))


register_scene(SceneFileScene())
