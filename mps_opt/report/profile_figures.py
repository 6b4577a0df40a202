"""Figures from the figure re-runs at the finest resolution: particle pressure p/(rho g h) against
height z/h at the last snapshot (report Fig. 5) and the probe pressure time series, standard vs
optimum, with their standard deviations over the measuring window (Fig. 6)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import new_figure

__all__ = ["FIGURES", "scales"]

FLUID = 0
ORDER = ("standard", "optimum")
COLOURS = {"standard": "tab:red", "optimum": "tab:blue"}


def scales(record: Mapping[str, Any]) -> tuple[float, float, float]:
    """(rho, g, h) of a still-water record's config: rho g h is the pressure scale, h the length."""
    cfg = record["config"]
    return float(cfg["fluid"]["rho"]), float(cfg["fluid"]["gravity"]), float(cfg["scene"]["height"])


def _runs(ctx: ReportContext) -> list[tuple[str, Mapping[str, Any]]]:
    return [(n, ctx.figure_data[n]) for n in ORDER if n in ctx.figure_data]


def _point(labels: Mapping[str, Any], sep: str = " ") -> str:
    """The study inputs of a figure run's labels, e.g. 'beta 1, gamma 1'."""
    return ", ".join(f"{k}{sep}{v:g}" for k, v in labels.items() if k not in ("dh", "dim"))


def _title(name: str, run: Mapping[str, Any]) -> str:
    lab = run["labels"]
    return f"{name} ({_point(lab)}), dh {lab['dh']:g}: {run['record']['status']}"


def draw_profile(ctx: ReportContext) -> Figure:
    """Scatter of fluid-particle p/(rho g h) vs z/h with the hydrostatic line (H - z)/h, H = h."""
    runs = [(n, r) for n, r in _runs(ctx) if r["snapshot"] is not None]
    fig, axes = new_figure(1, len(runs), panel=(3.8, 3.6), sharey=True)
    for ax, (name, run) in zip(axes[0], runs):
        rho, g, h = scales(run["record"])
        snap = run["snapshot"]
        fluid = snap["type"] == FLUID
        z = snap["pos"][fluid, run["record"]["config"]["scene"]["dim"] - 1] / h
        p = snap["pressure"][fluid] / (rho * g * h)
        ax.plot(p, z, ".", ms=2, color=COLOURS[name], alpha=0.6, label="particles")
        zz = np.linspace(0.0, 1.0, 20)
        ax.plot(1.0 - zz, zz, "k--", lw=1, label="hydrostatic")
        scatter = (run["record"].get("metrics") or {}).get("pressure_scatter_pct")
        extra = f"\nscatter about hydrostatic {scatter:.2f} % of ρgh" if isinstance(scatter, (int, float)) else ""
        ax.set_title(_title(name, run) + extra, fontsize=8)
        ax.set_xlabel("pressure p / ρgh")
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("height z / h")
    return fig


def sampling(run: Mapping[str, Any]) -> dict[str, float] | None:
    """How a figure run's time series was sampled: the median sample spacing (s), the mean time step
    (simulated s / steps, s) and the mean number of steps per sample; None without a series."""
    series = run.get("series")
    if series is None or series.empty or "t" not in series or len(series) < 2:
        return None
    t = np.asarray(series["t"], dtype=float)
    spacing = float(np.median(np.diff(t)))
    timings = run["record"].get("timings") or {}
    steps, simulated = timings.get("steps"), timings.get("simulated_s")
    dt = float(simulated) / float(steps) if isinstance(steps, (int, float)) and steps and \
        isinstance(simulated, (int, float)) else float("nan")
    per = (float(steps) / (len(t) - 1)) if isinstance(steps, (int, float)) and steps else float("nan")
    return {"spacing_s": spacing, "dt_s": dt, "steps_per_sample": per, "samples": len(t)}


def sampling_text(info: Mapping[str, float] | None) -> str:
    """E.g. 'sampled every time step, mean dt 2.02 ms' or 'sampled every 10.6 ms (94 Hz, about 5 time steps);
    faster oscillation is aliased'."""
    if info is None:
        return "sampling unknown"
    if np.isfinite(info["steps_per_sample"]) and info["steps_per_sample"] < 1.05:
        return f"sampled every time step, mean dt {info['dt_s'] * 1e3:.3g} ms"
    steps = f", about {info['steps_per_sample']:.0f} time steps" if np.isfinite(info["steps_per_sample"]) else ""
    return (f"sampled every {info['spacing_s'] * 1e3:.3g} ms ({1.0 / info['spacing_s']:.0f} Hz{steps}); "
            f"faster oscillation is aliased")


ZOOM_SAMPLES = 40
"""Sample intervals shown in Fig. 6's lower panel, a zoom into the middle of the measuring window (all of the
window if it is shorter)."""


def draw_probe(ctx: ReportContext) -> Figure:
    """Probe pressure p/(rho g h) against time, measuring window shaded, std in the legend and the sampling
    in the title (in the legend if the runs differ); below, a zoom of ZOOM_SAMPLES samples with each sample
    marked, so an oscillation near the sampling rate reads as what it is."""
    fig, axes = new_figure(2, 1, panel=(7.4, 2.6), gridspec_kw={"height_ratios": [1.6, 1.0]})
    ax, zoom = axes[0, 0], axes[1, 0]
    window, t_end = None, 0.0
    runs = [(n, r) for n, r in _runs(ctx) if not r["series"].empty and "probe_pressure" in r["series"]]
    hows = {n: sampling_text(sampling(r)) for n, r in runs}
    same = len(set(hows.values())) == 1
    spacing = min((sampling(r) or {"spacing_s": np.inf})["spacing_s"] for _, r in runs) if runs else np.inf
    for name, run in runs:
        series = run["series"]
        rho, g, h = scales(run["record"])
        metrics = run["record"].get("metrics") or {}
        std = metrics.get("pressure_std_pct")
        std_text = f"std {std:.2f} % of ρgh" if isinstance(std, (int, float)) else "std n/a"
        p = series["probe_pressure"] / (rho * g * h)
        ax.plot(series["t"], p, lw=0.8, color=COLOURS[name],
                label=f"{name} ({_point(run['labels'], ' = ')}): {std_text}" + ("" if same else f"; {hows[name]}"))
        zoom.plot(series["t"], p, "-o", lw=0.8, ms=2.5, color=COLOURS[name])
        window = metrics.get("window_start_s", window)
        t_end = max(t_end, float(series["t"].max()))
    if isinstance(window, (int, float)) and t_end > window:
        ax.axvspan(window, t_end, color="grey", alpha=0.12, label="measuring window")
    ax.set_xlim(0.0, t_end or None)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("probe pressure p / ρgh")
    ax.set_title("Probe pressure near the floor at the tank centre; "
                 + (next(iter(hows.values())) if same and hows else "sampling per run in the legend"), fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    if runs and np.isfinite(spacing):
        start = window if isinstance(window, (int, float)) and t_end > window else 0.0
        mid = 0.5 * (start + t_end)
        lo, hi = max(start, mid - 0.5 * ZOOM_SAMPLES * spacing), min(t_end, mid + 0.5 * ZOOM_SAMPLES * spacing)
        zoom.set_xlim(lo, hi)
        inside = [(r["series"]["probe_pressure"] / float(np.prod(scales(r["record"]))))[
            (r["series"]["t"] >= lo) & (r["series"]["t"] <= hi)] for _, r in runs]
        inside = np.concatenate([v.to_numpy(float) for v in inside]) if inside else np.array([])
        if len(inside):
            pad = 0.05 * (inside.max() - inside.min() or abs(inside.max()) or 1.0)
            zoom.set_ylim(inside.min() - pad, inside.max() + pad)
        ax.axvspan(lo, hi, color="black", alpha=0.15, lw=0)
        zoom.set_title(f"zoom into the measuring window ({int(round((hi - lo) / spacing))} sample intervals, dark "
                       "band above; dots: samples)", fontsize=8)
    zoom.set_xlabel("time t (s)")
    zoom.set_ylabel("probe pressure p / ρgh")
    return fig


def _probe_caption(ctx: ReportContext) -> str:
    hows = {n: sampling_text(sampling(r)) for n, r in _runs(ctx) if not r["series"].empty}
    how = (next(iter(hows.values())) if len(set(hows.values())) == 1 else
           "; ".join(f"{n}: {h}" for n, h in hows.items()))
    return ("Probe pressure (near the floor at the tank centre) of the figure re-runs, in units of ρgh; the legend "
            f"gives its std over the shaded measuring window, computed from these samples. Sampling: {how}. Lower "
            "panel: a short stretch of the window with every sample marked.")


def _has(ctx: ReportContext, what: str) -> bool:
    runs = _runs(ctx)
    if what == "snapshot":
        return any(r["snapshot"] is not None for _, r in runs)
    return any(not r["series"].empty for _, r in runs)


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig5_pressure_profile", "Pressure vs height at the finest resolution (report Fig. 5)",
               lambda c: ("Pressure p/ρgh of every fluid particle against height z/h at the last snapshot of "
                          "the figure re-runs (standard and optimum, finest dh); dashed: hydrostatic (h - z)/h."),
               lambda c: _has(c, "snapshot"), draw_profile),
    FigureSpec("fig6_probe_pressure", "Pressure oscillation at the probe (report Fig. 6)",
               _probe_caption, lambda c: _has(c, "series"), draw_probe),
)
