"""Figures drawn from the runs table: compression ratio vs the study's last input per resolution (report
Fig. 2: vs gamma, one line per beta), wall time per run vs each accuracy metric coloured by each input, and
a per-point comparison of the resolutions (e.g. 2D vs 3D) for studies without surfaces."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import display, new_figure
from mps_opt.analysis.select import parse_thresholds
from mps_opt.analysis.study_analysis import rows_of

__all__ = ["FIGURES"]

ACCURACY = ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct")
MARKERS = ("o", "s", "^", "D", "v", "P")
WALL = "timings.wall_s"


def _threshold(ctx: ReportContext, name: str) -> float | None:
    for t in parse_thresholds(ctx.analysis.thresholds):
        if t.objective == name:
            return t.value
    return None


def _norm(axis) -> Normalize:
    """Colour scale of an input: its domain (linear; (0, 1) for beta, gamma) or its range (log)."""
    if axis.log:
        return LogNorm(axis.lo, axis.hi)
    lo, hi = axis.domain
    return Normalize(lo, hi)


def draw_compression(ctx: ReportContext) -> Figure:
    """Measured compression ratio vs the last input, one panel per resolution: on a two-input grid one line
    per level of the first input (Fig. 2: vs gamma, one line per beta), else points coloured by the first."""
    a = ctx.analysis
    x_axis, c_axis = a.study.axes[-1], a.study.axes[0]
    fig, axes = new_figure(1, len(a.resolutions), panel=(4.0, 3.2), sharey=True)
    cmap = colormaps["viridis"]
    lines = a.study.is_grid and len(a.study.axes) == 2
    if lines:
        levels = sorted({p[0] for p in a.study.points})
        norm = Normalize(min(levels), max(levels) if max(levels) > min(levels) else min(levels) + 1)
    else:
        norm = _norm(c_axis)
    limit = _threshold(ctx, "compression_ratio")
    for ax, res in zip(axes[0], a.resolutions):
        rows = rows_of(a.results, res)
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
        if limit is not None:
            ax.axhline(limit, color="black", ls="--", lw=0.8, label=f"threshold {limit:g}")
            ax.legend(fontsize=7)
        ax.set_xlabel(x_axis.name)
        if x_axis.log:
            ax.set_xscale("log")
        ax.set_title(res.label, fontsize=9)
    axes[0, 0].set_ylabel(display("compression_ratio"))
    if len(a.study.axes) > 1:
        fig.colorbar(ScalarMappable(norm, cmap), ax=axes[0, -1], label=c_axis.name)
    return fig


def draw_speed_accuracy(ctx: ReportContext) -> Figure:
    """Wall time per run (s) vs each accuracy metric; one row per input, coloured by it."""
    a = ctx.analysis
    metrics = [m for m in ACCURACY if m in a.results.columns]
    fig, axes = new_figure(len(a.study.axes), len(metrics), panel=(3.4, 3.0))
    logs = {n: o.log for n, o in a.study.surrogate.objectives.items()}
    for i, axis in enumerate(a.study.axes):
        colour_by = axis.name
        sc = None
        for j, name in enumerate(metrics):
            ax = axes[i, j]
            for marker, res in zip(MARKERS, a.resolutions):
                rows = rows_of(a.results, res)
                sc = ax.scatter(rows[name], rows[WALL], c=rows[colour_by], cmap="viridis", norm=_norm(axis),
                                marker=marker, s=18, edgecolors="none", label=res.label)
            values = a.results[name].replace([np.inf, -np.inf], np.nan).dropna()
            if logs.get(name) and len(values) and values.min() > 0 and values.max() > 10 * values.min():
                ax.set_xscale("log")  # only over more than a decade, so the axis keeps labelled ticks
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(display(name), fontsize=8)
            ax.set_ylabel("wall time per run, s", fontsize=8)
            if j == 0:
                ax.legend(fontsize=7)
        if sc is not None:
            fig.colorbar(sc, ax=axes[i, -1], label=colour_by)
    return fig


def draw_resolution_comparison(ctx: ReportContext) -> Figure:
    """Bars per design point of each accuracy metric, one bar per resolution."""
    a = ctx.analysis
    metrics = [m for m in ACCURACY if m in a.results.columns]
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
        limit = _threshold(ctx, name)
        if limit is not None:
            ax.axhline(limit, color="black", ls="--", lw=0.8)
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
            f"{axes[-1].name}, {by}; red crosses: diverged; dashed: threshold.")


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig2_compression_vs_gamma", "Compression ratio vs gamma (report Fig. 2)", _compression_caption,
               lambda c: _has_runs(c) and _sampled(c) and _vs_gamma(c), draw_compression),
    FigureSpec("fig2_compression", "Compression ratio vs the last input (report Fig. 2)", _compression_caption,
               lambda c: _has_runs(c) and _sampled(c) and not _vs_gamma(c), draw_compression),
    FigureSpec("fig_resolutions", "Metrics per point and resolution",
               lambda c: (f"Measured metrics of each ({', '.join(c.analysis.study.inputs)}) point, one bar per "
                          "resolution."),
               lambda c: _has_runs(c) and not _sampled(c), draw_resolution_comparison),
    FigureSpec("fig_speed_accuracy", "Speed vs accuracy",
               lambda c: ("Wall time per run against each accuracy metric; marker: resolution; colour: one row "
                          f"per input ({', '.join(c.analysis.study.inputs)}). max_velocity in units of sqrt(g h)."),
               lambda c: _has_runs(c) and WALL in c.analysis.results.columns, draw_speed_accuracy),
)
