"""Figures drawn from the runs table: compression ratio vs the study's last input per resolution (report
Fig. 2: vs gamma, one line per beta), compute time per simulated second vs each accuracy metric coloured by
each input, and a per-point comparison of the resolutions (e.g. 2D vs 3D) for studies without surfaces."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import axis_label, display, new_figure, set_value_ticks
from mps_opt.analysis.select import parse_thresholds
from mps_opt.analysis.study_analysis import rows_of
from mps_opt.runs.results import CPU_RATE, LOOP_RATE, WALL, cost_column

__all__ = ["FIGURES"]

ACCURACY = ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct")
MARKERS = ("o", "s", "^", "D", "v", "P")
COST_LABELS = {CPU_RATE: "CPU s per simulated s", LOOP_RATE: "time-loop s per simulated s (wall clock)",
               WALL: "wall time per run (s)"}
NEAR = 0.5
"""Fig. 2 draws the threshold when it lies within this fraction of the data's span outside the data."""


def _threshold(ctx: ReportContext, name: str) -> Any:
    return next((t for t in parse_thresholds(ctx.analysis.thresholds) if t.objective == name), None)


def _cost_column(df) -> str | None:
    """The per-run cost the speed-accuracy figure plots: the time loop's CPU seconds per simulated second
    (no setup, no compile, no machine load, and a run that diverged early is not cheap); records written
    before CPU time was recorded fall back to the loop's wall seconds, then to the wall time per run."""
    return cost_column(df, (CPU_RATE, LOOP_RATE, WALL))


def _norm(axis) -> Normalize:
    """Colour scale of an input: its domain (linear; (0, 1) for beta, gamma) or its range (log)."""
    if axis.log:
        return LogNorm(axis.lo, axis.hi)
    lo, hi = axis.domain
    return Normalize(lo, hi)


def _y_range(lo: float, hi: float, limit: float | None) -> tuple[tuple[float, float], bool]:
    """Y limits of Fig. 2 around the data [lo, hi] (5 % margin), and whether the threshold ``limit`` is
    inside or near (NEAR x span) them and so drawn (the limits then include it)."""
    span = hi - lo if hi > lo else max(abs(hi) * 0.01, 1e-6)
    near = limit is not None and lo - NEAR * span <= limit <= hi + NEAR * span
    if near:
        lo, hi = min(lo, limit), max(hi, limit)
        span = hi - lo
    return (lo - 0.05 * span, hi + 0.05 * span), near


def draw_compression(ctx: ReportContext) -> Figure:
    """Measured compression ratio vs the last input, one panel per resolution: on a two-input grid one line
    per level of the first input (Fig. 2: vs gamma, one line per beta), else points coloured by the first.
    The y axis follows the data; the threshold is drawn only inside or near it, else stated in the legend."""
    a = ctx.analysis
    x_axis, c_axis = a.study.axes[-1], a.study.axes[0]
    fig, axes = new_figure(1, len(a.resolutions), panel=(4.0, 3.3), sharey=True)
    cmap = colormaps["viridis"]
    lines = a.study.is_grid and len(a.study.axes) == 2
    if lines:
        levels = sorted({p[0] for p in a.study.points})
        norm = Normalize(min(levels), max(levels) if max(levels) > min(levels) else min(levels) + 1)
    else:
        norm = _norm(c_axis)
    t = _threshold(ctx, "compression_ratio")
    shown = []
    for ax, res in zip(axes[0], a.resolutions):
        rows = rows_of(a.results, res)
        shown.append(rows["compression_ratio"].to_numpy(float))
        groups = rows.groupby(c_axis.name) if lines else [(None, rows)]
        for level, grp in groups:
            grp = grp.sort_values(x_axis.name)
            if grp.duplicated(list(a.study.inputs)).any():  # replicates: each realisation, and their mean
                ax.plot(grp[x_axis.name], grp["compression_ratio"], ".", ms=2, color="0.6")
                grp = grp.groupby(list(a.study.inputs), as_index=False).agg(
                    compression_ratio=("compression_ratio", "mean"),
                    status=("status", lambda s: "ok" if (s == "ok").all() else "diverged")).sort_values(x_axis.name)
            colour = cmap(norm(level)) if lines else (
                "tab:blue" if len(a.study.axes) == 1 else cmap(norm(grp[c_axis.name].to_numpy(float))))
            if lines or len(a.study.axes) == 1:
                ax.plot(grp[x_axis.name], grp["compression_ratio"], "-o", ms=3, lw=1, color=colour)
            else:
                ax.scatter(grp[x_axis.name], grp["compression_ratio"], c=colour, s=14)
            bad = grp[grp["status"] != "ok"]
            ax.plot(bad[x_axis.name], bad["compression_ratio"], "rx", ms=7, ls="none")
        ax.set_xlabel(axis_label(x_axis))
        if x_axis.log:
            ax.set_xscale("log")
        ax.set_title(res.label, fontsize=9)
    values = np.concatenate(shown) if shown else np.array([])
    values = values[np.isfinite(values)]
    if len(values):
        ylim, near = _y_range(float(values.min()), float(values.max()), t.value if t is not None else None)
        axes[0, 0].set_ylim(*ylim)  # shared by every panel
    else:
        near = t is not None
    if t is not None:
        for ax in axes[0]:
            if near:
                ax.axhline(t.value, color="black", ls="--", lw=0.9, label=f"threshold {t.op} {t.value:g}")
            else:
                side = "below" if t.value < axes[0, 0].get_ylim()[0] else "above"
                ax.plot([], [], ls="none", label=f"threshold {t.op} {t.value:g}: {side} the axis")
            ax.legend(fontsize=7, loc="best")
    axes[0, 0].set_ylabel(display("compression_ratio"))
    if len(a.study.axes) > 1:
        fig.colorbar(ScalarMappable(norm, cmap), ax=axes[0, -1], label=axis_label(c_axis))
    return fig


def _metrics(ctx: ReportContext) -> list[str]:
    """The accuracy metrics the runs figures show: the still-water ones the runs table holds, else the study's
    own fitted objectives (a rotating or dam-break study records none of the still-water metrics)."""
    return ([m for m in ACCURACY if _has_column(ctx, m)]
            or [m for m in ctx.analysis.study.surrogate.objectives if _has_column(ctx, m)])


def _has_column(ctx: ReportContext, name: str) -> bool:
    """The runs table has the column and at least one finite value in it."""
    df = ctx.analysis.results
    return name in df.columns and bool(np.isfinite(pd.to_numeric(df[name], errors="coerce")).any())


def draw_speed_accuracy(ctx: ReportContext) -> Figure:
    """Time-loop seconds per simulated second (else wall time per run) vs each accuracy metric; one row per
    input, coloured by it."""
    a = ctx.analysis
    metrics = _metrics(ctx)
    cost = _cost_column(a.results)
    fig, axes = new_figure(len(a.study.axes), len(metrics), panel=(3.4, 3.0))
    logs = {n: o.log for n, o in a.study.surrogate.objectives.items()}
    costs = a.results[cost].replace([np.inf, -np.inf], np.nan).dropna()
    log_cost = len(costs) and costs.min() > 0 and costs.max() > 10 * costs.min()
    for i, axis in enumerate(a.study.axes):
        colour_by = axis.name
        sc = None
        for j, name in enumerate(metrics):
            ax = axes[i, j]
            for marker, res in zip(MARKERS, a.resolutions):
                rows = rows_of(a.results, res)
                sc = ax.scatter(rows[name], rows[cost], c=rows[colour_by], cmap="viridis", norm=_norm(axis),
                                marker=marker, s=18, edgecolors="none", label=res.label)
            values = a.results[name].replace([np.inf, -np.inf], np.nan).dropna()
            if logs.get(name) and len(values) and values.min() > 0 and values.max() > 10 * values.min():
                ax.set_xscale("log")  # only over more than a decade; ticks labelled in the metric's units
                set_value_ticks(ax.xaxis, float(values.min()), float(values.max()), True)
            if log_cost:
                ax.set_yscale("log")
                set_value_ticks(ax.yaxis, float(costs.min()), float(costs.max()), True)
            ax.set_xlabel(display(name), fontsize=8)
            ax.set_ylabel(COST_LABELS[cost], fontsize=8)
            if j == 0:
                ax.legend(fontsize=7)
        if sc is not None:
            fig.colorbar(sc, ax=axes[i, -1], label=axis_label(axis))
    return fig


def draw_resolution_comparison(ctx: ReportContext) -> Figure:
    """Bars per design point of each accuracy metric, one bar per resolution."""
    a = ctx.analysis
    metrics = _metrics(ctx)
    points = list(a.study.points)
    fig, axes = new_figure(1, len(metrics), panel=(3.6, 3.2))
    width = 0.8 / max(len(a.resolutions), 1)
    x = np.arange(len(points))
    names = list(a.study.inputs)
    for ax, name in zip(axes[0], metrics):
        for k, res in enumerate(a.resolutions):
            rows = rows_of(a.results, res).groupby(names)[name].mean()  # replicates: their mean
            values = [rows.get(p if len(p) > 1 else p[0], np.nan) for p in points]
            ax.bar(x + (k - (len(a.resolutions) - 1) / 2) * width, values, width, label=res.label)
        ax.set_xticks(x, ["(" + ", ".join(f"{v:g}" for v in p) + ")" for p in points], rotation=30, fontsize=7)
        ax.set_title(display(name), fontsize=9)
        t = _threshold(ctx, name)
        if t is not None:
            ax.axhline(t.value, color="black", ls="--", lw=0.8)
    axes[0, 0].legend(fontsize=7)
    return fig


def _has_runs(ctx: ReportContext) -> bool:
    return bool(ctx.analysis.resolutions)


def _sampled(ctx: ReportContext) -> bool:
    """A design over ranges or levels (not a list of points)."""
    return ctx.analysis.study.design != "points"


def _vs_gamma(ctx: ReportContext) -> bool:
    return ctx.analysis.study.inputs[-1] == "gamma"


def _compression_caption(ctx: ReportContext) -> str:
    axes = ctx.analysis.study.axes
    by = (f"one line per {axes[0].name} (colour)" if ctx.analysis.study.is_grid and len(axes) == 2 else
          f"colour: {axes[0].name}" if len(axes) > 1 else "one line per resolution")
    return (f"Measured compression ratio (mean surface height in the window / initial) of every run against "
            f"{axes[-1].name}, {by}; red crosses: diverged. The y axis follows the data; dashed: the threshold, "
            "drawn when it lies inside or near that range (otherwise the legend says on which side of the axis "
            "it is).")


def _speed_caption(ctx: ReportContext) -> str:
    cost = _cost_column(ctx.analysis.results)
    what = {CPU_RATE: "CPU seconds of each run's time loop (process time, all threads; kernel compile and "
                      "scene setup excluded) per simulated second",
            LOOP_RATE: "Seconds of each run's time loop (kernel compile and scene setup excluded) per simulated "
                       "second (record field timings.cpu_s_per_simulated_s)"}.get(cost, "Wall time per run")
    note = {CPU_RATE: " CPU time does not grow with machine load.",
            LOOP_RATE: " These records predate the CPU-time field: this one is timed on the wall clock, so on a "
                       "loaded machine it still includes time spent waiting for a core."}.get(
        cost, " Wall time includes machine load.")
    return (f"{what} against each accuracy metric; marker: resolution; colour: one row per input "
            f"({', '.join(ctx.analysis.study.inputs)}).{note}")


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig2_compression_vs_gamma", "Compression ratio vs gamma (report Fig. 2)", _compression_caption,
               lambda c: _has_runs(c) and _sampled(c) and _vs_gamma(c) and _has_column(c, "compression_ratio"),
               draw_compression),
    FigureSpec("fig2_compression", "Compression ratio vs the last input (report Fig. 2)", _compression_caption,
               lambda c: _has_runs(c) and _sampled(c) and not _vs_gamma(c) and _has_column(c, "compression_ratio"),
               draw_compression),
    FigureSpec("fig_resolutions", "Metrics per point and resolution",
               lambda c: (f"Measured metrics of each ({', '.join(c.analysis.study.inputs)}) point, one bar per "
                          "resolution."),
               lambda c: _has_runs(c) and not _sampled(c) and bool(_metrics(c)), draw_resolution_comparison),
    FigureSpec("fig_speed_accuracy", "Speed vs accuracy", _speed_caption,
               lambda c: _has_runs(c) and _cost_column(c.analysis.results) is not None and bool(_metrics(c)),
               draw_speed_accuracy),
)
