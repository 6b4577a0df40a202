"""Shared figure helpers: Agg-backed Figure objects (no pyplot, no global state), markers for the
standard point (e.g. beta = gamma = 1) and the optimum, axis labels from the study axes, and the objective
display names."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["LABELS", "new_figure", "save", "mark_points", "label_axes", "display"]

LABELS: Mapping[str, str] = {
    "max_velocity": "max |u| / sqrt(g h)",
    "gradient_error_pct": "pressure-gradient error %",
    "compression_ratio": "compression ratio (volume / initial)",
    "pressure_std_pct": "probe pressure std % of rho g h",
    "pressure_scatter_pct": "pressure scatter % of rho g h",
    "probe_mean_error_pct": "probe mean pressure error %",
}
"""Axis and legend names of the record metrics (units included)."""
DPI = 110


def display(name: str) -> str:
    """Readable name of a metric (falls back to the column name)."""
    return LABELS.get(name, name)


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


def mark_points(ax: Axes, optimum: Mapping[str, Any] | None, legend: bool = False, edge: str = "black", *,
                axes: Sequence[Any], standard: Mapping[str, float] | None = None) -> None:
    """Star at the study's standard point (if any); circle at the optimum (open if it is not feasible).

    ``axes`` are the two plotted study axes (mps_opt.study.axes.Axis: x, then y)."""
    x, y = axes[0].name, axes[1].name
    if standard is not None:
        ax.plot([standard[x]], [standard[y]], marker="*", ms=13, color="gold", mec="black", ls="none",
                label=f"standard {_point_label(axes, standard, 'g')}", zorder=5, clip_on=False)
    if optimum is not None:
        face = "white" if optimum.get("feasible") else "none"
        ax.plot([optimum[x]], [optimum[y]], marker="o", ms=9, mfc=face, mec=edge, mew=1.8,
                ls="none", label=f"optimum {_point_label(axes, optimum, 'f')}", zorder=5, clip_on=False)
    if legend:
        ax.legend(loc="best", fontsize=6, framealpha=0.7)


def label_axes(ax: Axes, title: str | None = None, *, axes: Sequence[Any] = ()) -> None:
    """Axis labels from the plotted study axes (x, then y if given; log scale where the axis is log) and
    an optional title."""
    for a, set_label, set_scale in zip(axes, (ax.set_xlabel, ax.set_ylabel), (ax.set_xscale, ax.set_yscale)):
        set_label(a.name + (f" ({a.unit})" if a.unit else ""))
        if a.log:
            set_scale("log")
    if title:
        ax.set_title(title, fontsize=9)
