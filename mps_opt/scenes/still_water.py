"""Still water under gravity in a tank: the report's stability/accuracy test case (seed section 3).

2D: rectangular tank of width `width` filled to `height`; 3D: vertical cylinder of diameter `diameter`.
Particle spacing l0 = dh * height. Starts from the lattice at rest with hydrostatic pressure as the PPE's
first warm start. Reference speed sqrt(g h). Default end time 1.5 s; measuring window t >= end/3."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernel.params import ConfigError, param
from .. import metrics as M
from . import register_scene
from .base import SceneSetup
from .geometry import box_tank, cylinder_tank, wall_layers


@dataclass(frozen=True)
class StillWaterParams:
    """Geometry of the still-water tank (m)."""

    dim: int = param(2, choices=(2, 3), doc="2 = rectangular tank, 3 = cylinder")
    dh: float = param(0.025, lo=0.0, hi=0.125, lo_open=True, doc="particle size / water depth")
    height: float = param(0.1, lo=0.0, hi=100.0, lo_open=True, unit="m", doc="water depth h")
    width: float | None = param(None, lo=0.0, hi=1000.0, lo_open=True, unit="m", optional=True,
                                doc="2D tank width (default = height)")
    diameter: float | None = param(None, lo=0.0, hi=1000.0, lo_open=True, unit="m", optional=True,
                                   doc="3D cylinder diameter (default = height)")
    aspect: float | None = param(None, lo=0.0, hi=100.0, lo_open=True, optional=True,
                                 doc="width (2D) or diameter (3D) / height, instead of giving width or diameter")
    freeboard: float = param(0.3, lo=0.05, hi=5.0, doc="wall height above the water / height")
    window_start: float = param(1.0 / 3.0, lo=0.0, hi=1.0, hi_open=True, doc="measuring window start / end time")
    settle_speed: float = param(0.1, lo=0.0, hi=10.0, lo_open=True,
                                doc="settling test: the detrended probe window starts once every sampled max fluid "
                                    "speed stays below this x sqrt(g h), not before window_start, and must keep "
                                    "a third of the run")
    probe_height: float = param(0.1, lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                                doc="pressure probe height above the floor / height (at the tank centre)")


class StillWaterSampler:
    """Per sample: max speed, hydrostatic fit over inner fluid, probe pressure, surface height; max_velocity is
    the largest |u| of any step in the window (run loop), the rest are window statistics of the samples."""

    def __init__(self, setup_info: dict, rho: float, g: float, window_start: float, settle_speed: float = 0.1):
        self.i = setup_info
        self.rho, self.g = rho, g
        self.window_start = window_start
        self.settle_speed = settle_speed
        self.rows: list[tuple] = []

    def sample(self, t, pos, vel, p, dirichlet, fluid):
        i = self.i
        inner = fluid & ~dirichlet
        slope, _ = M.hydrostatic_fit(pos, p, inner)
        heights = M.column_heights(pos, fluid, i["l0"], i["bin_lo"], i["bin_hi"])
        if i["bin_mask"] is not None:
            heights = heights[i["bin_mask"]]
        surface = float(np.nanmean(heights))
        self.rows.append((t, M.max_speed(vel, fluid), slope,
                          M.probe_pressure(pos, p, fluid, i["probe"], i["probe_radius"]), surface,
                          M.hydrostatic_scatter_pct(pos, p, inner, surface, self.rho, self.g, i["h"])))

    def finish(self, steps):
        h, rho, g = self.i["h"], self.rho, self.g
        a = np.array(self.rows, dtype=float).reshape(-1, 6)
        t, speed, slope, probe, surface, scatter = a.T
        w = M.window_mask(t, self.window_start)
        grad_err = np.abs(slope / (rho * g) - 1.0) * 100.0
        # detrended probe std over the settled part of the run (settling test: metrics.settle_time), which must
        # leave at least a third of the run; otherwise over the measuring window all the same, flagged settled = 0
        settled_at = M.settle_time(t, speed, float(t[w][0]), self.settle_speed * math.sqrt(g * h))
        if np.isfinite(settled_at) and t[-1] - settled_at < t[-1] / 3.0 - 1e-9:
            settled_at = float("nan")
        sw = t >= settled_at if np.isfinite(settled_at) else w
        detrended, drift = M.detrended_std(t[sw], probe[sw])
        metrics = {
            "max_velocity": steps.window_max(min(self.window_start, float(t[w][0]))) / math.sqrt(g * h),
            "gradient_error_pct": float(np.mean(grad_err[w])),
            "compression_ratio": float(np.mean(surface[w]) / self.i["h0_measured"]),
            "final_compression_ratio": float(surface[-1] / self.i["h0_measured"]),
            "pressure_std_pct": float(np.std(probe[w]) / (rho * g * h) * 100.0),
            "pressure_std_detrended_pct": detrended / (rho * g * h) * 100.0,
            "pressure_drift_pct_per_s": drift / (rho * g * h) * 100.0,
            "settled": float(np.isfinite(settled_at)),
            "settle_time_s": settled_at,
            "detrended_window_s": float(t[sw][-1] - t[sw][0]) if sw.any() else float("nan"),
            "probe_mean_error_pct": float((np.mean(probe[w]) / self.i["probe_hydrostatic"] - 1.0) * 100.0),
            "pressure_scatter_pct": float(np.mean(scatter[w])),
            "window_start_s": float(t[w][0]) if w.any() else float("nan"),
            "samples": int(w.sum()),
        }
        series = {"max_speed": speed, "hydrostatic_slope": slope, "probe_pressure": probe,
                  "surface_height": surface, "gradient_error_pct": grad_err, "pressure_scatter_pct": scatter}
        return metrics, series


class StillWater:
    name = "still_water"
    Params = StillWaterParams
    warmup = {"scene.dh": "0.125"}
    """Coarsest allowed case: what a sweep worker runs once to load the compiled kernel."""
    defaults = {"run.courant": 0.5}
    """Courant 0.5: the PPE source carries 1/dt^2, so still water is quieter at larger dt (measured:
    docs/kernel.md); the scene has no fast flow that would need a smaller step. The viscosity default is derived
    from the depth (derived_defaults)."""
    reference_nu = 1.0e-4
    """Kinematic viscosity (m^2/s) of the screened tank: hydrostatic tests in public MPS codes raise nu to 1e-4
    (the tank tests the pressure solution; real-water viscosity leaves lattice noise undamped for seconds)."""
    default_end_time = 1.5
    reference_height = 0.1
    """Depth (m) at which the defaults were screened; end time and sampling scale with sqrt(h / this)."""

    def end_time(self, cfg) -> float:
        """Default end time (s): 1.5 s for the screened square tank (h = w = 0.1 m), i.e. t sqrt(g/h) = 14.9 (4.2
        periods of its first sloshing mode), scaled with sqrt(h/g) and, for a tank wider than deep, with
        width/height: the start-up wave crosses the tank at sqrt(g h), so a wide tank needs as many crossings as the
        square one to settle (measured: width/height 4 at d/h 0.025 still carries 0.05 sqrt(g h) at t = 1.25 s and
        0.015 after 1.5 s; README, still water on other tanks). The step count per unit of t sqrt(g/h) does not
        depend on h."""
        s = cfg.scene
        return (self.default_end_time * math.sqrt(s.height / self.reference_height)
                * max(1.0, self.across(s) / s.height))

    def derived_defaults(self, cfg) -> dict:
        """nu (m^2/s) that keeps the screened tank's Re_h = h sqrt(g h) / nu = 990 (h = 0.1 m, nu = 1e-4, g = 9.81)
        at every depth and gravity, i.e. nu = 1e-4 (h / 0.1 m)^1.5 (g / 9.81)^0.5: the still-water noise is set by
        Re_h, and at nu = 1e-4 a 0.5 m tank (Re_h = 11 000) keeps 0.1 sqrt(g h) of lattice noise for ever
        (README, still-water shapes). An explicit fluid.nu (e.g. 1e-6 for water) wins."""
        s, g = cfg.scene, cfg.fluid.gravity
        return {"fluid.nu": self.reference_nu * (s.height / self.reference_height) ** 1.5 * math.sqrt(g / 9.81)}

    @staticmethod
    def across(s) -> float:
        """Tank width (2D) or diameter (3D) in m: the explicit value, else aspect x height, else the height."""
        explicit = s.width if s.dim == 2 else s.diameter
        if explicit is not None:
            return explicit
        return (s.aspect or 1.0) * s.height

    def check(self, cfg) -> None:
        s = cfg.scene
        n_depth = round(1.0 / s.dh)
        if n_depth < 8:
            raise ConfigError(f"scene.dh = {s.dh!r}: gives {n_depth} particles over the depth; allowed in (0, 0.125]")
        explicit = "width" if s.dim == 2 else "diameter"
        if s.aspect is not None and getattr(s, explicit) is not None:
            raise ConfigError(f"scene.aspect = {s.aspect!r} and scene.{explicit} = {getattr(s, explicit)!r}: give one "
                              "of them, not both")
        across = self.across(s)
        if across / (s.dh * s.height) < 8:
            raise ConfigError(f"scene.{'width' if s.dim == 2 else 'diameter'} = {across!r}: fewer than 8 particles "
                              f"across at dh = {s.dh}; allowed >= {8 * s.dh * s.height:g} m")

    def build(self, cfg) -> SceneSetup:
        s, k = cfg.scene, cfg.kernel
        h = s.height
        l0 = s.dh * h
        nz = int(round(h / l0))
        wall_top = int(round(h * (1.0 + s.freeboard) / l0))
        n_wall, n_dummy = wall_layers(k.re_number_density, k.re_gradient, k.re_laplacian)
        if s.dim == 2:
            width = self.across(s)
            nx = int(round(width / l0))
            pos, ptype = box_tank(2, l0, (nx,), wall_top, (nx, nz), n_wall, n_dummy)
            centre = np.array([nx * l0 / 2])
            bin_lo, bin_hi, bin_mask = np.array([0.0]), np.array([nx * l0]), None
        else:
            diameter = self.across(s)
            rc = diameter / 2.0 / l0
            pos, ptype = cylinder_tank(l0, rc, wall_top, nz, n_wall, n_dummy)
            centre = np.zeros(2)
            m = int(math.ceil(rc))
            bin_lo, bin_hi = np.array([-m * l0] * 2), np.array([m * l0] * 2)
            cx = (np.arange(2 * m) + 0.5 - m) * l0
            gx, gy = np.meshgrid(cx, cx, indexing="ij")
            bin_mask = (np.sqrt(gx**2 + gy**2) < (rc - 0.5) * l0).ravel()
        rho, g = cfg.fluid.rho, cfg.fluid.gravity
        z = pos[:, -1]
        depth_top = nz * l0
        p0 = np.where(z < depth_top, rho * g * (depth_top - z), 0.0)
        probe = np.append(centre, s.probe_height * h)
        info = dict(l0=l0, h=h, probe=probe, probe_radius=2.1 * l0, bin_lo=bin_lo, bin_hi=bin_hi,
                    bin_mask=bin_mask, h0_measured=depth_top, probe_hydrostatic=rho * g * (depth_top - probe[-1]))
        end = cfg.run.end_time
        span = pos.max(axis=0) - pos.min(axis=0)
        margin = cfg.run.bbox_margin * span
        sampler = StillWaterSampler(info, rho, g, s.window_start * end, s.settle_speed)
        return SceneSetup(pos=pos, vel=np.zeros_like(pos), ptype=ptype, p0=p0, l0=l0, u_ref=math.sqrt(g * h),
                          length=h, bbox_lo=pos.min(axis=0) - margin, bbox_hi=pos.max(axis=0) + margin,
                          end_time=end, sample_interval=cfg.run.sample_interval or 0.01 * math.sqrt(h / self.reference_height),
                          sampler=sampler,
                          info={"l0": l0, "u_ref": math.sqrt(g * h), "window_start_s": s.window_start * end})


register_scene(StillWater())
