"""What a run measures: pure functions over particle arrays at one sample time, plus window statistics.

Conventions (SI): z is the last coordinate, floor at z = 0; the free-surface height of a column is the
highest fluid-particle centre in it plus l0/2 (so the initial lattice gives exactly the fill height); the
measuring window is the part of the run with t >= window_start * end_time (the scene states its fraction)."""
from __future__ import annotations

import numpy as np


def max_speed(vel: np.ndarray, fluid: np.ndarray) -> float:
    """Largest fluid-particle speed |u| (m/s); NaN-propagating."""
    if not fluid.any():
        return 0.0
    return float(np.sqrt((vel[fluid] ** 2).sum(axis=1)).max())


def column_heights(pos: np.ndarray, fluid: np.ndarray, l0: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Free-surface height (m) of each horizontal l0-wide bin inside [lo, hi) (one bin per lattice column):
    highest fluid centre + l0/2; empty bins are NaN."""
    dim = pos.shape[1]
    xy = pos[fluid, : dim - 1]
    z = pos[fluid, dim - 1]
    nb = np.maximum(1, np.round((hi - lo) / l0).astype(int))
    idx = np.floor((xy - lo) / l0).astype(int)
    ok = np.all((idx >= 0) & (idx < nb), axis=1)
    flat = np.ravel_multi_index(tuple(idx[ok].T), tuple(nb))
    top = np.full(int(np.prod(nb)), -np.inf)
    np.maximum.at(top, flat, z[ok])
    top[~np.isfinite(top)] = np.nan
    return top + 0.5 * l0


def hydrostatic_fit(pos: np.ndarray, p: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """Least-squares line p = a + s (-z) over `mask`: returns (slope s in Pa/m, intercept a in Pa)."""
    z = pos[mask, -1]
    if z.size < 3:
        return float("nan"), float("nan")
    A = np.stack([np.ones_like(z), -z], axis=1)
    coef, *_ = np.linalg.lstsq(A, p[mask], rcond=None)
    return float(coef[1]), float(coef[0])


def gradient_error_pct(slope: float, rho: float, g: float) -> float:
    """|s/(rho g) - 1| * 100: deviation of the fitted pressure gradient from hydrostatic (%)."""
    return abs(slope / (rho * g) - 1.0) * 100.0


def probe_pressure(pos: np.ndarray, p: np.ndarray, fluid: np.ndarray, point: np.ndarray, radius: float) -> float:
    """Mean pressure (Pa) of fluid particles within `radius` (m) of `point`; NaN if none is there."""
    d = np.sqrt(((pos - point) ** 2).sum(axis=1))
    sel = fluid & (d < radius)
    return float(p[sel].mean()) if sel.any() else float("nan")


def hydrostatic_scatter_pct(pos, p, mask, surface_z: float, rho: float, g: float, h: float) -> float:
    """RMS of (p - rho g (H - z)) over `mask` / (rho g h), % (the report's Fig. 5 scatter about the line)."""
    if not mask.any():
        return float("nan")
    dev = p[mask] - rho * g * (surface_z - pos[mask, -1])
    return float(np.sqrt(np.mean(dev**2)) / (rho * g * h) * 100.0)


def window_mask(t: np.ndarray, start: float) -> np.ndarray:
    """Samples in the measuring window t >= start (s); falls back to the last sample if none."""
    m = t >= start
    if not m.any() and t.size:
        m[-1] = True
    return m


def detrended_std(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(std of y about its least-squares line in t, slope of that line in y units per s): the fluctuation of a
    probe series without the slow drift of a settling tank. Population std (ddof 0), like np.std; NaN for < 3
    samples."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.size < 3 or not np.all(np.isfinite(y)):
        return float("nan"), float("nan")
    tc = t - t.mean()
    slope = float(np.dot(tc, y - y.mean()) / np.dot(tc, tc))
    resid = y - y.mean() - slope * tc
    return float(np.sqrt(np.mean(resid**2))), slope


def settle_time(t: np.ndarray, speed: np.ndarray, start: float, limit: float) -> float:
    """The settling test: first sample time >= start (s) from which every sampled speed stays below ``limit``;
    NaN if the series never settles (its last sample is at or above the limit, or no sample is late enough)."""
    t, speed = np.asarray(t, dtype=float), np.asarray(speed, dtype=float)
    late = t >= start
    above = np.flatnonzero(late & ~(speed < limit))
    first = int(np.flatnonzero(late)[0]) if late.any() else t.size
    idx = first if above.size == 0 else int(above[-1]) + 1
    return float(t[idx]) if idx < t.size else float("nan")


def interp_front(t_sim: np.ndarray, x_sim: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Surge-front position at the query times by linear interpolation (NaN outside the simulated range)."""
    out = np.interp(t_query, t_sim, x_sim, left=np.nan, right=np.nan)
    return out
