"""Figures over the plane of a two-input study (e.g. (beta, gamma)): response surfaces (report Fig. 3),
filter result under both diverged-run policies (Fig. 4), P(feasible) maps with 0.05 / 0.5 / 0.95
contours; and the LOO diagnostics of any study. One- and 3-4-input studies: mps_opt.report.slice_figures."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import display, label_axes, mark_points, new_figure
from mps_opt.analysis.select import parse_thresholds
from mps_opt.analysis.study_analysis import rows_of

__all__ = ["FIGURES"]

P_LEVELS = (0.05, 0.5, 0.95)
FEASIBLE_CMAP = ListedColormap(["#d9d9d9", "#74c476"])
THRESHOLD_COLOURS = ("tab:red", "tab:blue", "tab:purple", "tab:orange", "tab:brown")


def _has_surfaces(ctx: ReportContext) -> bool:
    return ctx.analysis.main is not None


def _planar(ctx: ReportContext) -> bool:
    return _has_surfaces(ctx) and ctx.n_inputs == 2


def _marks(ax, ctx: ReportContext, optimum, legend: bool = False, edge: str = "black") -> None:
    mark_points(ax, optimum, legend=legend, edge=edge, axes=ctx.axes, standard=ctx.analysis.study.standard)


def _threshold_lines(ax, ctx: ReportContext, means: dict, legend: bool) -> None:
    """Dashed contour of each thresholded objective at its threshold value."""
    B, G = ctx.analysis.grid
    for colour, t in zip(THRESHOLD_COLOURS, parse_thresholds(ctx.analysis.thresholds)):
        z = means.get(t.objective)
        if z is None or not (np.nanmin(z) < t.value < np.nanmax(z)):
            continue
        ax.contour(B, G, z, levels=[t.value], colors=[colour], linestyles="--", linewidths=1.2)
        if legend:
            ax.plot([], [], color=colour, ls="--", label=f"{t.objective} {t.op} {t.value:g}")


def _design_points(ax, ctx: ReportContext, res_label: str) -> None:
    """Sample points: ok as black dots, diverged / failed as red crosses."""
    res = next(r for r in ctx.analysis.resolutions if r.label == res_label)
    rows = rows_of(ctx.analysis.results, res)
    ok = rows["status"] == "ok"
    x, y = ctx.analysis.inputs
    ax.plot(rows.loc[ok, x], rows.loc[ok, y], "k.", ms=3, ls="none")
    if (~ok).any():
        ax.plot(rows.loc[~ok, x], rows.loc[~ok, y], "rx", ms=5, ls="none", label="diverged")


def draw_surfaces(ctx: ReportContext) -> Figure:
    """Rows: resolutions; columns: objectives; colour: surface mean (log10 for log surfaces)."""
    main = ctx.analysis.main
    B, G = ctx.analysis.grid
    objectives = list(ctx.analysis.study.surrogate.objectives)
    fig, axes = new_figure(len(main.surfaces), len(objectives), panel=(3.5, 3.0))
    for i, (res, by) in enumerate(main.means.items()):
        for j, name in enumerate(objectives):
            ax = axes[i, j]
            z = by.get(name)
            if z is None:
                ax.set_axis_off()
                ax.set_title(f"{res}: {name} not fitted", fontsize=8)
                continue
            log = main.surfaces[res][name].spec.log
            shown = np.log10(np.maximum(z, 1e-12)) if log else z
            cs = ax.contourf(B, G, shown, levels=20, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=("log10 " if log else "") + name, shrink=0.85)
            _threshold_lines(ax, ctx, {name: z}, legend=False)
            _design_points(ax, ctx, res)
            _marks(ax, ctx, main.optimum)
            label_axes(ax, f"{res}: {display(name)}", axes=ctx.axes)
    return fig


def draw_filter(ctx: ReportContext) -> Figure:
    """Rows: policies (primary first); columns: resolutions, then their intersection."""
    a = ctx.analysis
    B, G = a.grid
    policies = list(a.policies.values())
    n_res = len(a.resolutions)
    fig, axes = new_figure(len(policies), n_res + 1, panel=(3.3, 3.0))
    for i, pol in enumerate(policies):
        tag = "primary" if pol.policy == a.primary else "comparison"
        for j, res in enumerate([r.label for r in a.resolutions] + ["intersection"]):
            ax = axes[i, j]
            mask = pol.intersection if res == "intersection" else pol.masks[res]
            ax.pcolormesh(B, G, mask.astype(float), cmap=FEASIBLE_CMAP, vmin=0, vmax=1, shading="auto")
            if res != "intersection":
                _threshold_lines(ax, ctx, pol.means[res], legend=(j == 0))
                _design_points(ax, ctx, res)
            _marks(ax, ctx, pol.optimum, legend=(j == 0))
            label_axes(ax, f"{pol.policy} ({tag}) {res}: feasible {pol.areas[res]:.1%}", axes=ctx.axes)
    return fig


def draw_p_feasible(ctx: ReportContext) -> Figure:
    """P(feasible) per resolution and its minimum over resolutions (primary policy)."""
    a, main = ctx.analysis, ctx.analysis.main
    B, G = a.grid
    maps = dict(main.p)
    maps["min over resolutions"] = np.min(np.stack(list(main.p.values())), axis=0)
    fig, axes = new_figure(1, len(maps), panel=(3.6, 3.1))
    for ax, (res, p) in zip(axes[0], maps.items()):
        cs = ax.contourf(B, G, p, levels=np.linspace(0, 1, 21), cmap="magma", vmin=0, vmax=1)
        if np.nanmax(p) > min(P_LEVELS) and np.nanmin(p) < max(P_LEVELS):
            lines = ax.contour(B, G, p, levels=list(P_LEVELS), colors=["white", "cyan", "lime"],
                               linewidths=1.0)
            ax.clabel(lines, fmt="%.2f", fontsize=7)
        fig.colorbar(cs, ax=ax, label="P(feasible)", shrink=0.85)
        _marks(ax, ctx, main.optimum, edge="white")
        label_axes(ax, f"{main.policy}: {res}, max P = {np.nanmax(p):.2f}", axes=ctx.axes)
    return fig


def draw_loo(ctx: ReportContext) -> Figure:
    """Observed vs leave-one-out prediction in the fitted space (log for log surfaces), primary policy."""
    main = ctx.analysis.main
    objectives = list(ctx.analysis.study.surrogate.objectives)
    fig, axes = new_figure(len(main.surfaces), len(objectives), panel=(3.0, 2.9))
    for i, (res, by) in enumerate(main.surfaces.items()):
        for j, name in enumerate(objectives):
            ax = axes[i, j]
            s = by.get(name)
            if s is None:
                ax.set_axis_off()
                continue
            loo = s.loo()
            y = loo.y_fit
            pred = y - loo.residual
            lo, hi = float(min(y.min(), pred.min())), float(max(y.max(), pred.max()))
            pad = 0.05 * (hi - lo or 1.0)
            ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="grey", lw=0.8)
            ax.errorbar(y, pred, yerr=np.sqrt(loo.variance), fmt="o", ms=3, lw=0.6, alpha=0.8)
            space = "ln " if s.spec.log else ""
            ax.set_xlabel(f"observed {space}{name}", fontsize=8)
            ax.set_ylabel(f"LOO predicted {space}{name}", fontsize=8)
            hits = f"\nbounds: {', '.join(s.bounds_hit)}" if s.bounds_hit else ""
            ax.set_title(f"{res}: Q2 = {s.q2:.2f}, RMSE = {s.rmse:.3g}{hits}", fontsize=8)
    return fig


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig3_surfaces", "Response surfaces (report Fig. 3)",
               lambda c: ("Kriging mean per resolution and objective (primary policy "
                          f"'{c.analysis.primary}'); dashed: threshold; dots: runs, red crosses: diverged; "
                          "star: standard point (the scene's defaults); circle: optimum (open = not feasible)."),
               _planar, draw_surfaces),
    FigureSpec("fig4_filter", "Filter result (report Fig. 4)",
               lambda c: ("Green: every surface mean meets its threshold; per resolution and their "
                          "intersection; top row the primary policy, bottom row the other policy "
                          "('clip': diverged runs take the clip value; 'mask': left out, and P(stable) >= 0.5 "
                          "from the divergence classifier is required)."),
               _planar, draw_filter),
    FigureSpec("fig_p_feasible", "P(feasible)",
               lambda c: ("Product of the per-threshold probabilities from the GP posteriors (times P(stable) "
                          "under 'mask'); contours at 0.05, 0.5 and 0.95."),
               _planar, draw_p_feasible),
    FigureSpec("fig_loo", "Leave-one-out diagnostics",
               lambda c: "Observed vs LOO-predicted value per run (error bars: LOO std), fitted space.",
               _has_surfaces, draw_loo),
)
