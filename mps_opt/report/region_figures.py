"""The optimum region (mps_opt.analysis.optimum_region): P(best) over the inputs with the 95 % credible set
and the point optimum; one input: a curve, two: a map, three or four: not drawn (the table says it)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import axis_label, new_figure

__all__ = ["FIGURES"]


def _applies(ctx: ReportContext) -> bool:
    r = ctx.analysis.region
    return r is not None and len(r["axes"]) in (1, 2)


def draw_region(ctx: ReportContext) -> Figure:
    r = ctx.analysis.region
    opt = ctx.analysis.main.optimum
    names = list(r["axes"])
    labels = {a.name: axis_label(a) for a in ctx.analysis.study.axes}
    fig, axes = new_figure(1, 1, panel=(4.6, 3.8))
    ax = axes[0][0]
    if len(names) == 1:
        x = r["axes"][names[0]]
        ax.plot(x, r["p_best"], "-o", ms=2, lw=1)
        ax.fill_between(x, 0, r["p_best"], where=r["credible"], alpha=0.3, label="95 % credible set")
        ax.axvline(opt[names[0]], color="k", ls="--", lw=0.8, label="point optimum")
        ax.set_xlabel(labels.get(names[0], names[0]))
        ax.set_ylabel("P(best)")
    else:
        x, y = r["axes"][names[0]], r["axes"][names[1]]
        X, Y = np.meshgrid(x, y, indexing="ij")
        pc = ax.pcolormesh(X, Y, r["p_best"], shading="nearest", cmap="magma_r")
        fig.colorbar(pc, ax=ax, label="P(best)")
        ax.contour(X, Y, r["credible"].astype(float), levels=[0.5], colors="tab:cyan", linewidths=1.2)
        ax.plot(opt[names[0]], opt[names[1]], "*", color="tab:green", ms=12, label="point optimum")
        ax.set_xlabel(labels.get(names[0], names[0]))
        ax.set_ylabel(labels.get(names[1], names[1]))
        for k, a in enumerate(ctx.analysis.study.axes[:2]):
            if a.log:
                (ax.set_xscale if k == 0 else ax.set_yscale)("log")
    ax.set_title(f"P(best): max {r['p_best_max']:.2f}; 95 % set = {r['set_size']} of {r['feasible_nodes']} "
                 "feasible nodes", fontsize=8)
    ax.legend(fontsize=7, loc="best")
    return fig


FIGURES = (
    FigureSpec("fig_optimum_region", "The optimum as a region",
               lambda c: (f"Probability that each point has the lowest {c.analysis.study.select.score} (mean over "
                          f"resolutions), from {c.analysis.region['draws']} joint draws of the noise-free "
                          "surfaces over the feasible points; cyan: the smallest set holding 95 % of it. A "
                          "large set means the surface cannot tell these points apart."),
               _applies, draw_region),
)
