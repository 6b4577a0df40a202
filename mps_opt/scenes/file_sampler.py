"""The sampler of a scene file: the whole fluid's number-density volume and speed, and every zone's meter.

Per sample: each particle's volume (n0/n_i) l0^d (scenes.fluid_volume, one neighbour list per sample), then the
zones' values (scenes.zones), kept per zone. Metrics over the measuring window t >= window_start (s):
volume_ratio (mean V(t) / V(0)), final_volume_ratio, max_velocity (largest |u| of any step in the window, /
U_ref), and each zone's own summary prefixed with its name (e.g. `left_volume_share`, `outlet_flux`). Series:
volume (m^d), volume_ratio, max_speed (m/s) and `<zone>_<quantity>`. With `final_state`, the fluid particles'
positions (m, to 0.01 mm) and velocities (m/s, to 0.1 mm/s) at the last sample go to the record's profiles
(`final_fluid`), with the volume zones' share series (`shares`), so a study's report can draw the last state and
the shares against time of runs that wrote no snapshots."""
from __future__ import annotations

import numpy as np

from .. import metrics as M
from ..io.last_state import final_fluid_profile
from .zones import Sample


class SceneFileSampler:
    """Implements scenes.base.Sampler for a SceneFile's zones (SI units; see the module docstring)."""

    def __init__(self, zones, *, l0: float, dim: int, re: float, n0: float, up: np.ndarray, g: float, rho: float,
                 u_ref: float, window_start: float, final_state: bool = False):
        self.meters = [(z.name, z.start()) for z in zones]
        self.l0, self.dim, self.re, self.n0 = l0, dim, re, n0
        self.up, self.g, self.rho = np.asarray(up, dtype=float), g, rho
        self.u_ref, self.window_start = u_ref, window_start
        self.rows: list[tuple] = []
        self.zone_rows: dict[str, list[dict]] = {name: [] for name, _ in self.meters}
        self.final_state = final_state
        self.last: tuple | None = None

    def sample(self, t, pos, vel, p, dirichlet, fluid, volumes=None):
        """Measure one sample; `volumes` (m^d per particle) replaces the number-density volumes when a caller
        has them (scenes.seal_slab: a periodic 3D slab measured per unit depth in its 2D section)."""
        from .fluid_volume import number_density_all, particle_volumes

        if volumes is None:
            volumes = particle_volumes(number_density_all(pos, self.re), fluid, self.n0, self.l0, self.dim)
        s = Sample(t=t, pos=pos, vel=vel, p=p, dirichlet=dirichlet, fluid=fluid, volumes=volumes, l0=self.l0,
                   up=self.up, g=self.g, rho=self.rho)
        for name, meter in self.meters:
            self.zone_rows[name].append(meter.measure(s))
        self.rows.append((t, float(volumes[fluid].sum()), M.max_speed(vel, fluid)))
        if self.final_state:
            self.last = (t, pos[fluid], vel[fluid])

    def profiles(self) -> dict:
        """The last sample's fluid state when final_state is set (module docstring); else nothing."""
        if self.last is None:
            return {}
        t, pos, vel = self.last
        shares = {f"{name}_share": [round(r["share"], 5) for r in rows] for name, rows in self.zone_rows.items()
                  if rows and "share" in rows[0]}
        return {"final_fluid": final_fluid_profile(t, pos, vel),
                "shares": {"t": [round(r[0], 5) for r in self.rows], **shares}}

    def finish(self, steps):
        a = np.array(self.rows, dtype=float).reshape(-1, 3)
        t, volume, speed = a.T
        w = M.window_mask(t, self.window_start)
        ratio = volume / volume[0] if volume[0] > 0.0 else np.full_like(volume, np.nan)
        metrics = {"volume_ratio": float(np.mean(ratio[w])), "final_volume_ratio": float(ratio[-1]),
                   "max_velocity": steps.window_max(min(self.window_start, float(t[w][0]))) / self.u_ref,
                   "window_start_s": float(t[w][0]), "samples": int(w.sum())}
        series = {"volume": volume, "volume_ratio": ratio, "max_speed": speed}
        for name, meter in self.meters:
            rows = self.zone_rows[name]
            zone_series = {q: np.array([r[q] for r in rows], dtype=float) for q in rows[0]}
            series.update({f"{name}_{q}": v for q, v in zone_series.items()})
            metrics.update({f"{name}_{k}": v for k, v in meter.summary(t, zone_series, w).items()})
        return metrics, series
