"""Ingress metrics of a seal scene: when the ingress is steady, and how fast it goes then (docs/seal.md).

The steady-state rule, applied to the sampled series at the end of a run (and, with SteadyStop, after every
sample to end the run early: the series so far stands in for the whole run, so "final value" is the latest one,
and the run ends once it has been steady for STEADY_SPAN windows), reported as the time the run became steady:

* the front is steady from the earliest sample time after which its penetration stays within l0 of its final
  value (steady_since);
* the ingress into the cavity is steady from the earliest sample time after which the trailing-window rate
  r(t) = (V(t) - V(t - T)) / T of the volume V that has crossed the cavity's entrance stays within
  max(10 % of its final value, l0^d / T) of its final value (one particle volume per window is the resolution
  of a particle count);
* the run is steady from the later of the two, confirmed when at least one window T follows it;
  ingress_rate is then the least-squares slope of V over the steady part (m^3/s; m^2/s in 2D), NaN otherwise.

IngressSampler wraps a scene's sampler (scenes.file_sampler.SceneFileSampler) and adds these metrics, and the
fluid levels of two `depth` zones as heights (m along up), to what it reports. The record keeps no time series,
so it also adds the ingress series to the record's profiles (`ingress`: t, every flux zone's `crossed` volume and
the front's depth; at most PROFILE_POINTS samples, evenly thinned, the last kept), enough for a study's report to
draw ingress against time."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STEADY_SPAN = 2.0
"""Windows T the ingress must have been steady for before SteadyStop ends a run."""

RATE_TOLERANCE = 0.1
"""Relative band (of the final trailing rate) the ingress rate must stay in to count as steady."""

PROFILE_POINTS = 201
"""Largest number of samples of the ingress series kept in the record's profiles (the record stays small)."""


def steady_since(t: np.ndarray, x: np.ndarray, tol: float) -> float:
    """Earliest time of `t` (s) after which `x` stays within `tol` of its last value; NaN for an empty series."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if x.size == 0 or not math.isfinite(tol):
        return float("nan")
    off = np.flatnonzero(~(np.abs(x - x[-1]) <= tol))
    return float(t[off[-1] + 1]) if off.size else float(t[0])


def slope(t: np.ndarray, x: np.ndarray) -> float:
    """Least-squares slope dx/dt of the samples (NaN with fewer than two distinct times)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    if ok.sum() < 2 or np.ptp(t[ok]) <= 0.0:
        return float("nan")
    return float(np.polyfit(t[ok], x[ok], 1)[0])


def trailing_rate(t: np.ndarray, v: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, rates): (V(t) - V(t - window)) / window at every sample time t >= t[0] + window (V interpolated)."""
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    keep = t >= t[0] + window - 1e-12
    back = np.interp(t[keep] - window, t, v)
    return t[keep], (v[keep] - back) / window


@dataclass(frozen=True)
class IngressRule:
    """Which series the rule reads (zone names of the scene) and its window T (s)."""

    front: str
    cavity_inlet: str
    window: float
    levels: tuple = ()
    """(zone name, height of its station along up (m)) of `depth` zones reported as levels."""


def ingress_metrics(t: np.ndarray, series: dict, rule: IngressRule, l0: float, dim: int) -> dict[str, float]:
    """The steady time, steady flag, ingress rate and levels of one run's series (module docstring)."""
    t = np.asarray(t, dtype=float)
    crossed = np.asarray(series[f"{rule.cavity_inlet}_crossed"], dtype=float)
    depth = np.asarray(series[f"{rule.front}_depth"], dtype=float)
    nan = float("nan")
    t_front = steady_since(t, depth, l0)
    t_rate = nan
    if t.size >= 2 and t[-1] - t[0] >= 2.0 * rule.window:
        tr, r = trailing_rate(t, crossed, rule.window)
        t_rate = steady_since(tr, r, max(RATE_TOLERANCE * abs(r[-1]), l0**dim / rule.window))
    t_steady = max(t_front, t_rate) if math.isfinite(t_rate) else nan
    steady = math.isfinite(t_steady) and t[-1] - t_steady >= rule.window - 1e-12
    part = t >= t_steady if steady else np.zeros(t.shape, dtype=bool)
    out = {"ingress_volume": float(crossed[-1]), "ingress_steady_time_s": t_steady,
           "ingress_steady": 1.0 if steady else 0.0,
           "ingress_rate": slope(t[part], crossed[part]) if steady else nan}
    for zone, station in rule.levels:
        level = station + np.asarray(series[f"{zone}_depth"], dtype=float)
        out[f"{zone}_m"] = float(level[-1])
        series[f"{zone}_m"] = level
    return out


def _series_so_far(sampler) -> tuple[np.ndarray, dict]:
    """(t, {"<zone>_<quantity>": series}) of an IngressSampler's inner zone rows up to now."""
    t = np.array([r[0] for r in sampler.inner.rows], dtype=float)
    series = {}
    for name, rows in getattr(sampler.inner, "zone_rows", {}).items():
        if rows:
            series.update({f"{name}_{q}": np.array([r[q] for r in rows], dtype=float) for q in rows[0]})
    return t, series


@dataclass
class SteadyStop:
    """The scene's stop rule (SceneSetup.stop): a reason to end the run once the ingress rule (module docstring),
    applied to the series so far, has held for `span` s; None until then."""

    sampler: object
    span: float

    def __call__(self, t: float) -> str | None:
        s = self.sampler
        times, series = _series_so_far(s)
        if times.size < 3 or times[-1] - times[0] < 2.0 * s.rule.window + self.span:
            return None
        m = ingress_metrics(times, dict(series), s.rule, s.l0, s.dim)
        t_steady = m["ingress_steady_time_s"]
        if math.isfinite(t_steady) and times[-1] - t_steady >= self.span - 1e-12:
            return f"ingress steady since {t_steady:.3f} s for {times[-1] - t_steady:.3f} s (>= {self.span:.3f} s)"
        return None


class IngressSampler:
    """A scene sampler with the ingress metrics added (module docstring); everything else is the inner one's."""

    def __init__(self, inner, rule: IngressRule, l0: float, dim: int):
        self.inner, self.rule, self.l0, self.dim = inner, rule, l0, dim

    @property
    def rows(self):
        return self.inner.rows

    def sample(self, t, pos, vel, p, dirichlet, fluid, **kw):
        self.inner.sample(t, pos, vel, p, dirichlet, fluid, **kw)

    def finish(self, steps):
        metrics, series = self.inner.finish(steps)
        t = np.array([r[0] for r in self.inner.rows], dtype=float)
        metrics.update(ingress_metrics(t, series, self.rule, self.l0, self.dim))
        return metrics, series

    def profiles(self) -> dict:
        """The inner sampler's profiles and `ingress`: t (s), `<zone>_crossed` of every flux zone (m^3; m^2 in 2D)
        and `<front>_depth` (m), thinned to at most PROFILE_POINTS samples (module docstring)."""
        out = dict(self.inner.profiles()) if hasattr(self.inner, "profiles") else {}
        rows = self.inner.rows
        if not rows:
            return out
        n = len(rows)
        keep = np.unique(np.r_[np.arange(0, n, max(1, math.ceil(n / (PROFILE_POINTS - 1)))), n - 1])
        zone_rows = getattr(self.inner, "zone_rows", {})
        series = {"t": [round(float(rows[i][0]), 6) for i in keep]}
        for name, zr in zone_rows.items():
            if zr and "crossed" in zr[0]:
                series[f"{name}_crossed"] = [float(f"{zr[i]['crossed']:.5g}") for i in keep]
        front = zone_rows.get(self.rule.front)
        if front:
            series[f"{self.rule.front}_depth"] = [float(f"{front[i]['depth']:.5g}") for i in keep]
        out["ingress"] = series
        return out
