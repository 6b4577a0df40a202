"""Free surface in a container spinning about its vertical axis, against the exact forced vortex (seed section 4).

3D: a vertical cylinder of diameter D whose wall and dummy particles turn rigidly at omega (inertial frame, moving
walls). 2D: the slot analogue of width D in the rotating frame, with the centrifugal body force omega^2 x (the
Coriolis force of in-plane motion points out of the plane and is dropped); its exact surface differs from the
cylinder's (mps_opt.analytic). Non-dimensional inputs as in the report's Table 1: Fr = omega^2 R^2/(g h0) gives
omega, Re = omega R^2/nu gives nu (overriding fluid.nu; by default on the report's line Re = 289 sqrt(Fr), see
mps-notes.md). R and h0 are those of the particle lattice actually built (R from the fluid's cross-section, h0
from its layer count), so the stated Fr and Re are the simulated ones; the record gives omega and nu in SI.

Start: `rigid` (default) puts fluid and walls in rigid rotation at t = 0 with a flat surface and hydrostatic
pressure, so only the surface has to adjust (a damped axisymmetric slosh); `rest` spins the walls up from rest
over `ramp_time` (spin-up then takes ~ h0/sqrt(nu omega) more). Steady state: the rim-minus-centre rise of the
surface stays within `steady_band` h0 of its final value (see RotatingSampler). Metrics over t >= window_start * end:
surface_rms_error (/h0), volume_ratio, time_to_steady_s."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .. import analytic
from .. import metrics as M
from ..kernel.motion import RAMPS, RigidMotion
from ..kernel.params import ConfigError, param
from ..kernel.particles import FLUID
from . import register_scene
from .base import SceneSetup
from .geometry import box_tank, cylinder_tank, wall_layers

TABLE1_RE_OVER_SQRT_FR = 289.0
"""Re / sqrt(Fr) = R sqrt(g h0)/nu of the report's Table 1 (only omega was varied there; mps-notes.md)."""


@dataclass(frozen=True)
class RotatingCylinderParams:
    """Vessel, rotation and measurement of the rotating container (SI; non-dimensional where stated)."""

    dim: int = param(3, choices=(2, 3), doc="3 = cylinder with moving walls, 2 = slot in the rotating frame")
    dD: float = param(0.08, lo=0.0, hi=0.125, lo_open=True, doc="particle size / diameter (report: 0.08)")
    diameter: float = param(0.1, lo=0.0, hi=100.0, lo_open=True, unit="m", doc="D (3D) or slot width (2D)")
    depth: float | None = param(None, lo=0.0, hi=100.0, lo_open=True, unit="m", optional=True,
                                doc="initial depth h0 (default D/2)")
    froude: float = param(0.3, lo=0.0, hi=20.0, lo_open=True, doc="Fr = omega^2 R^2/(g h0)")
    reynolds: float | None = param(None, lo=1.0, hi=1e6, optional=True,
                                   doc="Re = omega R^2/nu (default 289 sqrt(Fr), the report's Table 1 line)")
    frame: str | None = param(None, choices=("inertial", "rotating"), optional=True,
                              doc="3D: inertial (moving walls) or rotating (fixed walls, centrifugal + Coriolis + "
                                  "Euler forces); default inertial in 3D; the 2D slot is always rotating")
    start: str = param("rigid", choices=("rigid", "paraboloid", "rest"),
                       doc="rigid rotation with a flat surface; rigid rotation with the exact surface; or rest")
    ramp_time: float = param(0.5, lo=0.0, hi=1e3, unit="s", doc="spin-up ramp of start = rest")
    ramp: str = param("cosine", choices=tuple(RAMPS), doc="spin-up shape of start = rest")
    freeboard: float = param(0.3, lo=0.05, hi=5.0, doc="wall above the sloshing allowance / h0")
    window_start: float = param(0.6, lo=0.0, hi=1.0, hi_open=True, doc="measuring window start / end time")
    steady_band: float = param(0.03, lo=0.0, hi=1.0, lo_open=True,
                               doc="steady once the (two-slosh-period mean) surface rise stays within this x h0 "
                                   "of its final value")


@dataclass(frozen=True)
class Vessel:
    """The built vessel: effective radius R and depth h0 (m) of the lattice, omega (rad/s), nu (m^2/s)."""

    dim: int
    radius: float
    depth: float
    omega: float
    nu: float
    l0: float
    g: float = 9.81

    def exact(self, r):
        """Exact steady surface height (m) at radius / distance from the axis r (m)."""
        f = analytic.forced_vortex_cylinder if self.dim == 3 else analytic.forced_vortex_slot
        return f(r, self.radius, self.depth, self.omega, self.g)

    @property
    def slosh_period(self) -> float:
        """Period (s) of the first axisymmetric (3D: k R = 3.8317) / symmetric (2D: k R = pi) surface mode."""
        k = (3.8317 if self.dim == 3 else math.pi) / self.radius
        return 2.0 * math.pi / math.sqrt(self.g * k * math.tanh(k * self.depth))

    @property
    def highest_surface(self) -> float:
        """Exact surface height at the wall (m)."""
        return float(self.exact(self.radius))


def vessel(cfg, l0: float, radius_cells: float, depth_cells: int) -> Vessel:
    """Vessel of the lattice built for cfg: omega from Fr, nu from Re (or the Table 1 line)."""
    s, g = cfg.scene, cfg.fluid.gravity
    if s.dim == 3:
        n_cells = _disc_cells(radius_cells)
        radius = math.sqrt(n_cells / math.pi) * l0
    else:
        radius = radius_cells * l0
    depth = depth_cells * l0
    omega = math.sqrt(s.froude * g * depth) / radius
    re = s.reynolds if s.reynolds is not None else TABLE1_RE_OVER_SQRT_FR * math.sqrt(s.froude)
    return Vessel(dim=s.dim, radius=radius, depth=depth, omega=omega, nu=omega * radius**2 / re, l0=l0, g=g)


def _disc_cells(radius_cells: float) -> int:
    """Lattice columns whose centre lies inside radius_cells (the fluid's cross-section in cells)."""
    m = int(math.ceil(radius_cells))
    c = np.arange(-m, m) + 0.5
    gx, gy = np.meshgrid(c, c, indexing="ij")
    return int((gx**2 + gy**2 < radius_cells**2).sum())


def rotating_frame_force(motion: RigidMotion, t: float, pos: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
    """Inertial forces per unit mass (m/s^2) over a step dt (s) in a frame turning at omega(t) about the z axis
    through the origin: centrifugal omega^2 (x, y), Coriolis -2 omega z x u and Euler -(d omega/dt) z x r.

    The Coriolis part is applied as the exact rotation of the horizontal velocity by -2 omega dt over the step
    (a = (R u - u)/dt), which keeps it energy-neutral: as a forward-Euler force it would add (2 omega dt)^2 of
    kinetic energy per step (measured: the slosh of a rigid start at Fr = 3 never settled). In 2D (x, z plane)
    only the centrifugal omega^2 x remains (the other two point out of the plane)."""
    om = motion.angular_speed(t)
    a = np.zeros_like(pos)
    a[:, 0] = om * om * pos[:, 0]
    if pos.shape[1] == 3:
        dom = motion.angular_acceleration(t)
        c, s = math.cos(2.0 * om * dt), math.sin(2.0 * om * dt)
        ux, uy = vel[:, 0], vel[:, 1]
        a[:, 1] = om * om * pos[:, 1]
        a[:, 0] += (c * ux + s * uy - ux) / dt + dom * pos[:, 1]
        a[:, 1] += (-s * ux + c * uy - uy) / dt - dom * pos[:, 0]
    return a


class RotatingSampler:
    """Free-surface profile h(r) and what follows from it, per sample.

    Radial bins l0 wide from the axis to R. In each bin h = mean over its free-surface (Dirichlet) fluid
    particles of centre height + l0/2 (+ (l0/2)(sqrt(1 + s^2) - 1) on a surface of measured slope s, since the
    centre sits l0/2 from the surface along its normal); a bin without one uses its highest fluid particle (the
    lattice at t = 0), and a bin without fluid is dry (h = 0). The error of a bin is the same mean taken of
    (z + offset - z_exact(r)) particle by particle, so bins do not smear the curvature. surface_rms_error: area-weighted RMS of the bin
    errors / h0. Volume: sum of h x bin area (annuli in 3D, strips in 2D), relative to the lattice's N l0^d. Rise: mean h of
    r >= 0.7 R minus mean h of r <= 0.3 R, / h0. Relative speed: RMS of |u - omega(t) x r| over the fluid (the
    rotating-frame velocity in 2D), / (omega R). Relative swirl (3D): mean angular velocity of the fluid about the
    axis relative to the walls, over r > 0.2 R, / omega (0 in rigid rotation)."""

    def __init__(self, v: Vessel, fluid, omega_of_t, inertial, window_start, band):
        self.v, self.fluid = v, fluid
        self.omega_of_t, self.inertial = omega_of_t, inertial
        self.window_start, self.band = window_start, band
        self.edges = np.arange(0.0, v.radius + 0.5 * v.l0, v.l0)
        self.edges[-1] = v.radius
        e = self.edges
        self.area = np.pi * np.diff(e**2) if v.dim == 3 else 2.0 * np.diff(e)
        centre = 0.5 * (e[1:] + e[:-1])
        self.centre = centre
        self.exact_bins = v.exact(centre)
        self.outer = centre >= 0.7 * v.radius
        self.inner = centre <= 0.3 * v.radius
        self.rows: list[tuple] = []
        self.heights: list[np.ndarray] = []
        self.errors: list[np.ndarray] = []
        self.volume0 = float(fluid.sum()) * v.l0 ** v.dim  # the lattice's own volume (exact at t = 0)

    def _bins(self, pos, dirichlet, f):
        """Per radial bin: (height m, error m) from the surface particles as the class docstring says."""
        v = self.v
        nb_ = self.edges.size - 1
        r = np.sqrt((pos[f, :-1] ** 2).sum(axis=1))
        z = pos[f, -1]
        b = np.clip(np.searchsorted(self.edges, r, side="right") - 1, 0, nb_ - 1)
        surf = dirichlet[f]
        n_s = np.bincount(b[surf], minlength=nb_)
        any_fluid = np.bincount(b, minlength=nb_) > 0
        zmax = np.full(nb_, -np.inf)
        np.maximum.at(zmax, b, z)

        def heights(offset):
            top = z + offset[b]
            h_s = np.bincount(b[surf], weights=top[surf], minlength=nb_)
            e_s = np.bincount(b[surf], weights=top[surf] - v.exact(r[surf]), minlength=nb_)
            with np.errstate(invalid="ignore", divide="ignore"):
                hmax = np.where(any_fluid, zmax + offset, 0.0)
                h = np.where(n_s > 0, h_s / n_s, hmax)
                err = np.where(n_s > 0, e_s / n_s, h - self.exact_bins)
            return h, err

        half = np.full(nb_, 0.5 * v.l0)
        h, _ = heights(half)
        # a surface particle's centre lies l0/2 from the surface along its normal: on a slope s that is
        # (l0/2) sqrt(1 + s^2) vertically (s from the measured profile itself; 1.1 l0 at the wall when Fr = 3)
        slope = np.gradient(h, self.centre) if nb_ > 1 else np.zeros(nb_)
        wet = h > 0.0
        return heights(np.where(wet, half * np.sqrt(1.0 + slope**2), half))

    def sample(self, t, pos, vel, p, dirichlet, fluid):
        v = self.v
        if v.dim == 3:  # the last state goes to the record (io.last_state) for the report's free-surface picture
            self.last = (t, pos[fluid], vel[fluid])
        h, err = self._bins(pos, dirichlet, fluid)
        rms = float(np.sqrt(np.sum(self.area * err**2) / self.area.sum()) / v.depth)
        volume = float(np.sum(self.area * h))
        rise = float((h[self.outer].mean() - h[self.inner].mean()) / v.depth)
        f = fluid
        u = vel[f].copy()
        if self.inertial:  # subtract the rigid rotation at the walls' current speed
            om = self.omega_of_t(t)
            u[:, 0] += om * pos[f, 1]
            u[:, 1] -= om * pos[f, 0]
        rel = float(np.sqrt((u**2).sum(axis=1).mean()))
        swirl = 0.0
        om = self.omega_of_t(t)
        if pos.shape[1] == 3 and om > 0.0:  # a 2D slot has no swirl
            x, y = pos[f, 0], pos[f, 1]
            r2 = x * x + y * y
            far = r2 > (0.2 * v.radius) ** 2
            if far.any():
                swirl = float(np.mean((x[far] * u[far, 1] - y[far] * u[far, 0]) / r2[far]) / om)
        self.rows.append((t, rms, volume, rise, rel, swirl))
        self.heights.append(h)
        self.errors.append(err)

    def _steady_time(self, t, rise):
        """First time after which the rise, averaged over a trailing window of two slosh periods (which removes
        particle noise but not a decaying slosh), stays within `band` of its mean over the last 20 % of the run.
        NaN when even the last 20 % leaves the band, i.e. no steady state was reached."""
        width = max(1, int(round(2.0 * self.v.slosh_period / max(t[1] - t[0], 1e-12)))) if t.size > 1 else 1
        width = min(width, rise.size)
        kernel = np.ones(width) / width
        smooth = np.convolve(rise, kernel, mode="full")[: rise.size]
        smooth[: width - 1] = np.cumsum(rise[: width - 1]) / np.arange(1, width)  # partial windows at the start
        late = t >= t[0] + 0.8 * (t[-1] - t[0])
        final = rise[late].mean()
        outside = np.abs(smooth - final) > self.band
        outside[0] = True  # a flat start is never the steady state
        if outside[late].any():
            return float("nan")
        if not outside.any():
            return float(t[0])
        return float(t[min(np.nonzero(outside)[0][-1] + 1, t.size - 1)])

    def finish(self, steps):
        a = np.array(self.rows, dtype=float).reshape(-1, 6)
        t, rms, volume, rise, rel, swirl = a.T
        w = M.window_mask(t, self.window_start)
        ts = self._steady_time(t, rise)
        v = self.v
        mean_err = np.mean(np.array(self.errors)[w], axis=0)
        metrics = {
            "surface_rms_error": float(np.mean(rms[w])),
            "surface_rms_error_mean_profile": float(np.sqrt(np.sum(self.area * mean_err**2) / self.area.sum())
                                                    / v.depth),
            "volume_ratio": float(np.mean(volume[w]) / self.volume0),
            "volume_change_pct": float(abs(np.mean(volume[w]) / self.volume0 - 1.0) * 100.0),  # either sign
            "final_volume_ratio": float(volume[-1] / self.volume0),
            "surface_rise": float(np.mean(rise[w])),
            "exact_surface_rise": float((self.exact_bins[self.outer].mean() - self.exact_bins[self.inner].mean())
                                        / v.depth),
            "time_to_steady_s": ts,
            "steady": bool(np.isfinite(ts) and ts <= self.window_start),
            "rotations_to_steady": ts * v.omega / (2.0 * math.pi) if np.isfinite(ts) else float("nan"),
            "relative_speed_rms": float(np.mean(rel[w]) / (v.omega * v.radius)),
            "relative_swirl": float(np.mean(swirl[w])),
            "window_start_s": float(t[w][0]) if w.any() else float("nan"),
            "samples": int(w.sum()),
        }
        series = {"surface_rms_error": rms, "volume": volume, "surface_rise": rise, "relative_speed_rms": rel,
                  "relative_swirl": swirl}
        return metrics, series

    def profiles(self):
        """Time-mean surface profile over the measuring window per radial bin, with the exact one there; in 3D
        also the last sample's fluid state (final_fluid, io.last_state)."""
        t = np.array([r[0] for r in self.rows])
        w = M.window_mask(t, self.window_start)
        h = np.mean(np.array(self.heights)[w], axis=0)
        err = np.mean(np.array(self.errors)[w], axis=0)
        v = self.v
        e = self.edges
        rc = 0.5 * (e[1:] + e[:-1])
        out = {"r_over_R": (rc / v.radius).tolist(), "z_over_h0": (h / v.depth).tolist(),
               "error_over_h0": (err / v.depth).tolist(), "exact_z_over_h0": (self.exact_bins / v.depth).tolist()}
        if getattr(self, "last", None) is not None:
            from ..io.last_state import final_fluid_profile

            out["final_fluid"] = final_fluid_profile(*self.last)
        return out


class RotatingCylinder:
    name = "rotating_cylinder"
    Params = RotatingCylinderParams
    warmup = {"scene.dD": "0.125"}
    """Coarsest allowed vessel: what a sweep worker runs once to load the compiled kernel."""
    resolution_key = "dD"
    """A design study's resolutions (its dh list) are this scene's particle size over the diameter."""
    defaults = {"run.courant": 0.2}
    """Courant 0.2 on U_ref = max(omega R, sqrt(g h0)): the slosh of a rigid start moves at the long-wave speed."""

    def end_time(self, cfg) -> float:
        """Default end time (s): 5 s, about twice the measured settling of a rigid start at D = 0.1 m (1.6-2.3 s at
        Fr = 3; docs/rotating.md), so the window t >= 0.6 end is steady; a `rest` start adds its ramp and 4 s of
        spin-up."""
        s = cfg.scene
        return 5.0 + (s.ramp_time + 4.0 if s.start == "rest" else 0.0)

    def check(self, cfg) -> None:
        s = cfg.scene
        if s.dim == 2 and s.frame == "inertial":
            raise ConfigError("scene.frame = 'inertial': the 2D slot exists only in the rotating frame; allowed for "
                              "dim 2: rotating or unset")
        if round(1.0 / s.dD) < 8:
            raise ConfigError(f"scene.dD = {s.dD!r}: fewer than 8 particles across; allowed in (0, 0.125]")
        depth = s.depth if s.depth is not None else s.diameter / 2.0
        if depth / (s.dD * s.diameter) < 4:
            raise ConfigError(f"scene.depth = {depth!r}: fewer than 4 particle layers at dD = {s.dD}; allowed >= "
                              f"{4 * s.dD * s.diameter:g} m")

    def build(self, cfg) -> SceneSetup:
        s, k = cfg.scene, cfg.kernel
        l0 = s.dD * s.diameter
        depth_cells = int(round((s.depth if s.depth is not None else s.diameter / 2.0) / l0))
        n_wall, n_dummy = wall_layers(k.re_number_density, k.re_gradient, k.re_laplacian)
        if s.dim == 3:
            radius_cells = s.diameter / 2.0 / l0
        else:
            radius_cells = int(round(s.diameter / l0)) / 2.0
        v = vessel(cfg, l0, radius_cells, depth_cells)
        rise = v.highest_surface - v.depth
        wall_top = int(math.ceil((v.highest_surface + max(rise, 0.0) + s.freeboard * v.depth) / l0))
        g = cfg.fluid.gravity
        fill = depth_cells
        if s.start == "paraboloid":
            fill = int(round(v.highest_surface / l0))
        if s.dim == 3:
            pos, ptype = cylinder_tank(l0, radius_cells, wall_top, fill, n_wall, n_dummy)
        else:
            nx = int(round(2 * radius_cells))
            pos, ptype = box_tank(2, l0, (nx,), wall_top, (nx, fill), n_wall, n_dummy)
            pos[:, 0] -= radius_cells * l0  # axis at x = 0
        surface = np.full(pos.shape[0], v.depth)
        if s.start == "paraboloid":  # keep the fluid cells below the exact surface, column by column
            r = np.sqrt((pos[:, :-1] ** 2).sum(axis=1))
            surface = np.round(v.exact(r) / l0) * l0
            keep = (ptype != FLUID) | (pos[:, -1] < surface)
            pos, ptype, surface = pos[keep], ptype[keep], surface[keep]
        fluid = ptype == FLUID
        moving = np.nonzero(~fluid)[0]
        rest = s.start == "rest"  # the paraboloid start is in rigid rotation too
        ramp_time = s.ramp_time if rest else 0.0
        motion = RigidMotion(index=moving, reference=pos[moving].copy(), centre=np.zeros(pos.shape[1]),
                             omega=v.omega, ramp_time=ramp_time, ramp=s.ramp if rest else "step")
        vel = np.zeros_like(pos)
        walls, body_force = None, None
        inertial = s.dim == 3 and (s.frame or "inertial") == "inertial"
        if inertial:
            walls = motion
            if not rest:
                vel[:, 0], vel[:, 1] = -v.omega * pos[:, 1], v.omega * pos[:, 0]
        else:
            body_force = functools.partial(rotating_frame_force, motion)
        rho = cfg.fluid.rho
        p0 = np.where(fluid, rho * g * (surface - pos[:, -1]), 0.0)
        p0 = np.maximum(p0, 0.0)
        u_ref = max(v.omega * v.radius, math.sqrt(g * v.depth))
        end = cfg.run.end_time
        reach = pos.max(axis=0) - pos.min(axis=0)
        margin = cfg.run.bbox_margin * reach
        sampler = RotatingSampler(v, fluid, motion.angular_speed, inertial, s.window_start * end, s.steady_band)
        re = v.omega * v.radius**2 / v.nu
        warn = ("scene.frame = rotating in 3D over-rises against the exact paraboloid (+24 % at Fr = 3, d/D = 0.08; "
                "+12 % at 0.04; docs/rotating.md): use it for cost estimates only") if s.dim == 3 and not inertial else None
        info = {"warning": warn} if warn else {}
        info = {**info, "l0": l0, "u_ref": u_ref, "omega_rad_s": v.omega, "nu_m2_s": v.nu,
                "radius_m": v.radius,
                "depth_m": v.depth, "froude": v.omega**2 * v.radius**2 / (g * v.depth), "reynolds": re,
                "rotation_period_s": 2.0 * math.pi / v.omega, "window_start_s": s.window_start * end,
                "wall_height_m": wall_top * l0}
        return SceneSetup(pos=pos, vel=vel, ptype=ptype, p0=p0, l0=l0, u_ref=u_ref, length=v.depth,
                          bbox_lo=pos.min(axis=0) - margin, bbox_hi=pos.max(axis=0) + margin, end_time=end,
                          sample_interval=cfg.run.sample_interval or 0.01, sampler=sampler, info=info,
                          walls=walls, body_force=body_force, nu=v.nu)


register_scene(RotatingCylinder())
