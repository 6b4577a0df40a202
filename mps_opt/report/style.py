"""Shared figure helpers: Agg-backed Figure objects (no pyplot, no global state), markers for the
standard point (e.g. beta = gamma = 1) and the optimum, axis labels from the study axes, the objective
display names (words with units) and tick labels in a quantity's own units on log scales."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, MaxNLocator, NullFormatter, NullLocator

__all__ = ["LABELS", "new_figure", "save", "mark_points", "label_axes", "display", "nice_ticks", "set_value_ticks",
           "axis_label", "optimum_marker"]

LABELS: Mapping[str, str] = {
    "max_velocity": "max |u| / √(gh)",
    "gradient_error_pct": "pressure-gradient error (%)",
    "compression_ratio": "compression ratio (volume / initial)",
    "pressure_std_pct": "probe pressure std (% of ρgh)",
    "pressure_std_detrended_pct": "probe pressure std, detrended (% of ρgh)",
    "pressure_scatter_pct": "pressure scatter about hydrostatic (% of ρgh)",
    "probe_mean_error_pct": "probe mean pressure error (%)",
}
"""Axis and legend names of the record metrics (units included)."""
DPI = 110
OPTIMUM_HALO = [patheffects.withStroke(linewidth=5.0, foreground="black")]
"""Black outline under the optimum's white ring: visible on dark and light colour maps alike."""


def display(name: str) -> str:
    """Readable name of a metric (falls back to the column name)."""
    return LABELS.get(name, name)


def axis_label(axis: Any) -> str:
    """A study axis' label: its name and, if it has one, its unit, e.g. 'gamma' or 'dt (s)'."""
    return axis.name + (f" ({axis.unit})" if axis.unit else "")


def nice_ticks(lo: float, hi: float, log: bool, n: int = 5) -> np.ndarray:
    """Tick values inside [lo, hi] in the quantity's own units, so labels never read as log10 values: on a log
    scale over a factor 3 or more the coarsest of 1 / 1-3 / 1-2-5 / 1-2-3-5-7 / 1-9 steps per decade giving 3 to
    n + 2 ticks, else (and on a linear scale) round linear steps."""
    lo, hi = float(min(lo, hi)), float(max(lo, hi))
    if log and lo > 0 and hi / lo >= 3.0:  # below a factor 3 the log scale is near linear: round linear steps
        decades = range(int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi))) + 1)
        for subs in ((1,), (1, 3), (1, 2, 5), (1, 2, 3, 5, 7), tuple(range(1, 10))):
            ticks = np.array([m * 10.0**k for k in decades for m in subs])
            ticks = ticks[(ticks >= lo * (1 - 1e-9)) & (ticks <= hi * (1 + 1e-9))]
            if 3 <= len(ticks) <= n + 2:
                return ticks
    ticks = MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    ticks = ticks[(ticks >= lo - 1e-9 * abs(hi - lo)) & (ticks <= hi + 1e-9 * abs(hi - lo))]
    if log:
        ticks = ticks[ticks > 0]
    if len(ticks) < 2:
        ticks = np.array([lo, hi])
    return ticks


def _tick_text(v: float) -> str:
    return f"{float(f'{v:.4g}'):g}"


def set_value_ticks(axis: Any, lo: float, hi: float, log: bool) -> None:
    """Ticks of a matplotlib axis (e.g. ``ax.xaxis`` or a colour bar's ``cb.ax.yaxis``) from nice_ticks,
    labelled in plain numbers; no minor tick labels."""
    ticks = nice_ticks(lo, hi, log)
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_ticklabels([_tick_text(t) for t in ticks])
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def new_figure(nrows: int, ncols: int, panel: tuple[float, float] = (3.6, 3.0),
               **subplot_kw: Any) -> tuple[Figure, np.ndarray]:
    """A Figure with an Agg canvas and a 2D array of axes of the given panel size (inches)."""
    fig = Figure(figsize=(panel[0] * ncols, panel[1] * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)
    return fig, axes


def save(fig: Figure, path: Path) -> Path:
    """Write the figure as PNG (atomically) and return the path."""
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=DPI)
    tmp.replace(path)
    return path


def _point_label(axes: Sequence[Any], point: Mapping[str, Any], fmt: str) -> str:
    values = [(f"{point[a.name]:g}" if fmt == "g" else a.fmt(point[a.name]) if a.log else f"{point[a.name]:.2f}")
              for a in axes]
    return values[0] if len(values) == 1 else "(" + ", ".join(values) + ")"


def optimum_marker(ax: Axes, x: float, y: float, feasible: bool, label: str | None = None) -> None:
    """The optimum: a large white ring with a black outline (filled white if it is feasible), on top."""
    ax.plot([x], [y], marker="o", ms=14, mfc="white" if feasible else "none", mec="white", mew=2.4, ls="none",
            label=label, zorder=6, clip_on=False, path_effects=OPTIMUM_HALO)


def mark_points(ax: Axes, optimum: Mapping[str, Any] | None, legend: bool = False, *,
                axes: Sequence[Any], standard: Mapping[str, float] | None = None) -> None:
    """Star at the study's standard point (if any); ring at the optimum (filled if it is feasible).

    ``axes`` are the two plotted study axes (mps_opt.study.axes.Axis: x, then y)."""
    x, y = axes[0].name, axes[1].name
    if standard is not None:
        ax.plot([standard[x]], [standard[y]], marker="*", ms=14, color="gold", mec="black", mew=1.2, ls="none",
                label=f"standard {_point_label(axes, standard, 'g')}", zorder=5, clip_on=False)
    if optimum is not None:
        optimum_marker(ax, optimum[x], optimum[y], bool(optimum.get("feasible")),
                       label=f"optimum {_point_label(axes, optimum, 'f')}"
                             + ("" if optimum.get("feasible") else " (not feasible)"))
    if legend:
        ax.legend(loc="best", fontsize=7, framealpha=0.8)


def label_axes(ax: Axes, title: str | None = None, *, axes: Sequence[Any] = ()) -> None:
    """Axis labels from the plotted study axes (x, then y if given; log scale where the axis is log) and
    an optional title."""
    for a, set_label, set_scale in zip(axes, (ax.set_xlabel, ax.set_ylabel), (ax.set_xscale, ax.set_yscale)):
        set_label(axis_label(a))
        if a.log:
            set_scale("log")
    if title:
        ax.set_title(title, fontsize=9)
