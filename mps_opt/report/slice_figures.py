"""Surface figures of studies that are not a plane: one input (curves with their bands) and three or four
inputs (2D slices through the optimum for every pair of inputs, the other inputs held at the optimum, and 1D
profiles through it with bands). Bands are +-2 surface std in the fitted space (log-normal for log surfaces),
so they are what P(feasible) is computed from. Two-input studies: mps_opt.report.surface_figures."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import display, label_axes, new_figure, optimum_marker
from mps_opt.report.surface_figures import FEASIBLE_CMAP, P_LEVELS, draw_field, threshold_note, weak_surface
from mps_opt.analysis.select import Grid, grid_points, parse_thresholds
from mps_opt.analysis.study_analysis import filter_surfaces, rows_of

__all__ = ["FIGURES", "slice_grid", "profile_grid", "axis_pairs"]

SLICE_N = 41
"""Nodes per side of a 2D slice."""
PROFILE_N = 121
"""Nodes of a 1D profile (and of a one-input curve)."""
BAND = 2.0
"""Band half-width in surface std (fitted space)."""
RES_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def axis_pairs(d: int) -> list[tuple[int, int]]:
    """Index pairs (i < j) of the inputs: the slices of a d-input study."""
    return list(itertools.combinations(range(d), 2))


def slice_grid(axes: Sequence[Any], through: Mapping[str, float], i: int, j: int, n: int = SLICE_N) -> Grid:
    """Grid over inputs i (x, columns) and j (y, rows), every other input at its value in ``through``."""
    X, Y = np.meshgrid(axes[i].range_values(n), axes[j].range_values(n))
    return tuple(X if k == i else Y if k == j else np.full(X.shape, float(through[a.name]))
                 for k, a in enumerate(axes))


def profile_grid(axes: Sequence[Any], through: Mapping[str, float], i: int, n: int = PROFILE_N) -> Grid:
    """Grid along input i, every other input at its value in ``through``."""
    x = axes[i].range_values(n)
    return tuple(x if k == i else np.full(x.shape, float(through[a.name])) for k, a in enumerate(axes))


def _band(surface: Any, grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and the +-BAND std band (objective units) of a surface along a grid."""
    mu, sigma = surface.predict_latent(grid_points(grid))
    to_obj = surface.spec.from_latent
    mean, _ = surface.predict(grid_points(grid))
    return mean, to_obj(mu - BAND * sigma), to_obj(mu + BAND * sigma)


def _threshold(ctx: ReportContext, name: str) -> Any:
    return next((t for t in parse_thresholds(ctx.analysis.thresholds) if t.objective == name), None)


def _vline(ax, ctx: ReportContext, axis: Any, optimum: Mapping[str, Any] | None) -> None:
    standard = ctx.analysis.study.standard
    if standard is not None:
        ax.axvline(standard[axis.name], color="goldenrod", ls=":", lw=1.2, label="standard")
    if optimum is not None:
        ax.axvline(optimum[axis.name], color="black", ls="-" if optimum.get("feasible") else "--", lw=1.0,
                   label=f"optimum {axis.fmt(optimum[axis.name])}")


def _objectives(ctx: ReportContext) -> list[str]:
    return list(ctx.analysis.study.surrogate.objectives)


def _has(ctx: ReportContext, dims: Sequence[int]) -> bool:
    return ctx.analysis.main is not None and ctx.n_inputs in dims


# --------------------------------------------------------------------------- one input


def draw_curves(ctx: ReportContext) -> Figure:
    """Rows: resolutions; columns: objectives; mean with its band, runs, threshold, optimum."""
    main, axis = ctx.analysis.main, ctx.axes[0]
    objectives = _objectives(ctx)
    grid = profile_grid(ctx.axes, main.optimum, 0)
    fig, axes = new_figure(len(main.surfaces), len(objectives), panel=(3.4, 2.8))
    for i, (res, by) in enumerate(main.surfaces.items()):
        rows = rows_of(ctx.analysis.results, next(r for r in ctx.analysis.resolutions if r.label == res))
        for j, name in enumerate(objectives):
            ax = axes[i, j]
            s = by.get(name)
            if s is None:
                ax.set_axis_off()
                ax.set_title(f"{res}: {name} not fitted", fontsize=8)
                continue
            mean, lo, hi = _band(s, grid)
            ax.fill_between(grid[0], lo, hi, color="tab:blue", alpha=0.2, lw=0, label=f"+-{BAND:g} std")
            ax.plot(grid[0], mean, color="tab:blue", lw=1.3, label="surface")
            ok = rows["status"] == "ok"
            ax.plot(rows.loc[ok, axis.name], rows.loc[ok, name], "k.", ms=4, label="runs")
            if (~ok).any():
                y = np.full(int((~ok).sum()), np.nanmax(mean))
                ax.plot(rows.loc[~ok, axis.name], y, "rx", ms=5, label="diverged")
            t = _threshold(ctx, name)
            if t is not None:
                ax.axhline(t.value, color="tab:red", ls="--", lw=0.9, label=f"{t.op} {t.value:g}")
            _vline(ax, ctx, axis, main.optimum)
            if s.spec.log:
                ax.set_yscale("log")
            label_axes(ax, f"{res}: {display(name)}", axes=ctx.axes)
            if i == 0 and j == 0:
                ax.legend(fontsize=6)
    return fig


def draw_filter_curves(ctx: ReportContext) -> Figure:
    """Rows: policies; columns: resolutions and their intersection; green where feasible."""
    a, axis = ctx.analysis, ctx.axes[0]
    x = a.grid[0]
    policies = list(a.policies.values())
    labels = [r.label for r in a.resolutions] + ["intersection"]
    fig, axes = new_figure(len(policies), len(labels), panel=(3.0, 2.0))
    for i, pol in enumerate(policies):
        for j, res in enumerate(labels):
            ax = axes[i, j]
            mask = pol.intersection if res == "intersection" else pol.masks[res]
            ax.fill_between(x, 0, mask.astype(float), step="mid", color=FEASIBLE_CMAP(1.0), lw=0)
            _vline(ax, ctx, axis, pol.optimum)
            ax.set_ylim(0, 1.05)
            ax.set_yticks([])
            label_axes(ax, f"{pol.policy} {res}: feasible {pol.areas[res]:.1%}", axes=ctx.axes)
    return fig


def draw_p_curves(ctx: ReportContext) -> Figure:
    """P(feasible) along the input per resolution and their minimum (primary policy)."""
    a, main, axis = ctx.analysis, ctx.analysis.main, ctx.axes[0]
    fig, axes = new_figure(1, 1, panel=(5.0, 3.0))
    ax = axes[0, 0]
    for colour, (res, p) in zip(RES_COLOURS, main.p.items()):
        ax.plot(a.grid[0], p, color=colour, lw=1.2, label=res)
    ax.plot(a.grid[0], np.min(np.stack(list(main.p.values())), axis=0), "k-", lw=2, label="min over resolutions")
    for level in P_LEVELS:
        ax.axhline(level, color="grey", lw=0.6, ls=":")
    _vline(ax, ctx, axis, main.optimum)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("P(feasible)")
    label_axes(ax, f"{main.policy}", axes=ctx.axes)
    ax.legend(fontsize=7)
    return fig


# --------------------------------------------------------------------------- three or four inputs


def _slice_title(ctx: ReportContext, i: int, j: int) -> str:
    others = [a for k, a in enumerate(ctx.axes) if k not in (i, j)]
    opt = ctx.analysis.main.optimum
    return ", ".join(f"{a.name} = {a.fmt(opt[a.name])}" for a in others)


def _optimum_mark(ax, optimum: Mapping[str, Any], xa: Any, ya: Any) -> None:
    optimum_marker(ax, optimum[xa.name], optimum[ya.name], bool(optimum.get("feasible")))


def draw_slices(ctx: ReportContext) -> Figure:
    """Rows: resolution x objective; columns: input pairs; surface mean on the slice through the optimum."""
    main = ctx.analysis.main
    objectives = _objectives(ctx)
    pairs = axis_pairs(ctx.n_inputs)
    rows = [(res, name) for res in main.surfaces for name in objectives]
    fig, axes = new_figure(len(rows), len(pairs), panel=(3.3, 2.9))
    grids = {p: slice_grid(ctx.axes, main.optimum, *p) for p in pairs}
    for r, (res, name) in enumerate(rows):
        s = main.surfaces[res].get(name)
        runs = rows_of(ctx.analysis.results, next(x for x in ctx.analysis.resolutions if x.label == res))
        for c, (i, j) in enumerate(pairs):
            ax = axes[r, c]
            if s is None:
                ax.set_axis_off()
                continue
            grid = grids[(i, j)]
            z = s.predict(grid_points(grid))[0].reshape(grid[0].shape)
            draw_field(fig, ax, grid[i], grid[j], z, name, s.spec.log, weak_surface(s))
            t = _threshold(ctx, name)
            if t is not None and np.nanmin(z) < t.value < np.nanmax(z):
                ax.contour(grid[i], grid[j], z, levels=[t.value], colors=["red"], linestyles="--",
                           linewidths=1.6, zorder=4)
            xa, ya = ctx.axes[i], ctx.axes[j]
            ax.plot(runs[xa.name], runs[ya.name], ".", color="0.85", ms=2)
            _optimum_mark(ax, main.optimum, xa, ya)
            note = f"\n{threshold_note(t, z)}" if t is not None else ""
            label_axes(ax, f"{res}: {display(name)}\n{_slice_title(ctx, i, j)}{note}", axes=(xa, ya))
    return fig


def draw_profiles(ctx: ReportContext) -> Figure:
    """Rows: objectives; columns: inputs; mean and band per resolution along each input through the optimum."""
    main = ctx.analysis.main
    objectives = _objectives(ctx)
    fig, axes = new_figure(len(objectives), ctx.n_inputs, panel=(3.0, 2.5))
    for c, axis in enumerate(ctx.axes):
        grid = profile_grid(ctx.axes, main.optimum, c)
        for r, name in enumerate(objectives):
            ax = axes[r, c]
            for colour, (res, by) in zip(RES_COLOURS, main.surfaces.items()):
                s = by.get(name)
                if s is None:
                    continue
                mean, lo, hi = _band(s, grid)
                ax.fill_between(grid[c], lo, hi, color=colour, alpha=0.15, lw=0)
                ax.plot(grid[c], mean, color=colour, lw=1.2, label=res)
                if s.spec.log:
                    ax.set_yscale("log")
            t = _threshold(ctx, name)
            if t is not None:
                ax.axhline(t.value, color="tab:red", ls="--", lw=0.9)
            _vline(ax, ctx, axis, main.optimum)
            ax.set_ylabel(display(name), fontsize=8)
            label_axes(ax, None, axes=(axis,))
            if r == 0 and c == 0:
                ax.legend(fontsize=6)
    return fig


def _slice_filters(ctx: ReportContext, policy: Any) -> dict[tuple[int, int], dict[str, Any]]:
    return {p: filter_surfaces(policy.surfaces, policy.stability, ctx.analysis.thresholds,
                               slice_grid(ctx.axes, ctx.analysis.main.optimum, *p), names=ctx.analysis.inputs)
            for p in axis_pairs(ctx.n_inputs)}


def draw_slice_filter(ctx: ReportContext) -> Figure:
    """Rows: policies; columns: input pairs; green where feasible at every resolution, on the slice."""
    a = ctx.analysis
    pairs = axis_pairs(ctx.n_inputs)
    policies = list(a.policies.values())
    fig, axes = new_figure(len(policies), len(pairs), panel=(3.0, 2.6))
    for r, pol in enumerate(policies):
        filters = _slice_filters(ctx, pol)
        for c, (i, j) in enumerate(pairs):
            ax = axes[r, c]
            grid = slice_grid(ctx.axes, a.main.optimum, i, j)
            inter = filters[(i, j)]["intersection"]
            ax.pcolormesh(grid[i], grid[j], inter.astype(float), cmap=FEASIBLE_CMAP, vmin=0, vmax=1, shading="auto")
            _optimum_mark(ax, pol.optimum, ctx.axes[i], ctx.axes[j])
            label_axes(ax, f"{pol.policy}: feasible at every dh {inter.mean():.0%}\n{_slice_title(ctx, i, j)}",
                       axes=(ctx.axes[i], ctx.axes[j]))
    return fig


def draw_slice_p(ctx: ReportContext) -> Figure:
    """Min over resolutions of P(feasible) on each slice through the optimum (primary policy)."""
    main = ctx.analysis.main
    pairs = axis_pairs(ctx.n_inputs)
    filters = _slice_filters(ctx, main)
    fig, axes = new_figure(1, len(pairs), panel=(3.2, 2.8))
    for c, (i, j) in enumerate(pairs):
        ax = axes[0, c]
        grid = slice_grid(ctx.axes, main.optimum, i, j)
        p = np.min(np.stack(list(filters[(i, j)]["p"].values())), axis=0)
        cs = ax.contourf(grid[i], grid[j], p, levels=np.linspace(0, 1, 21), cmap="magma", vmin=0, vmax=1)
        if np.nanmax(p) > min(P_LEVELS) and np.nanmin(p) < max(P_LEVELS):
            lines = ax.contour(grid[i], grid[j], p, levels=list(P_LEVELS), colors=["white", "cyan", "lime"],
                               linewidths=1.4)
            for text in ax.clabel(lines, fmt="%.2f", fontsize=9, inline=True):
                text.set_color("black")
                text.set_bbox(dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        fig.colorbar(cs, ax=ax, label="P(feasible)", shrink=0.85)
        _optimum_mark(ax, main.optimum, ctx.axes[i], ctx.axes[j])
        label_axes(ax, f"min over dh\n{_slice_title(ctx, i, j)}", axes=(ctx.axes[i], ctx.axes[j]))
    return fig


_POLICY_TEXT = ("'clip': diverged runs take the clip value; 'mask': left out, and P(stable) >= 0.5 from the "
                "divergence classifier is required")

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig3_curves", "Response curves (report Fig. 3, one input)",
               lambda c: (f"Kriging mean (line) and +-{BAND:g} std band per resolution and objective (primary "
                          f"policy '{c.analysis.primary}'); dots: runs, red crosses: diverged runs; dashed: "
                          "threshold; vertical lines: optimum (solid = feasible) and the standard point (dotted)."),
               lambda c: _has(c, (1,)), draw_curves),
    FigureSpec("fig4_filter_curves", "Filter result (report Fig. 4, one input)",
               lambda c: ("Green: every surface mean meets its threshold; per resolution and their intersection; "
                          f"one row per policy ({_POLICY_TEXT})."),
               lambda c: _has(c, (1,)), draw_filter_curves),
    FigureSpec("fig_p_feasible_curves", "P(feasible) (one input)",
               lambda c: ("Product of the per-threshold probabilities from the GP posteriors (times P(stable) "
                          "under 'mask') per resolution; black: the minimum over resolutions."),
               lambda c: _has(c, (1,)), draw_p_curves),
    FigureSpec("fig3_slices", "Response surfaces on 2D slices through the optimum (report Fig. 3)",
               lambda c: ("Kriging mean per resolution and objective (primary policy "
                          f"'{c.analysis.primary}') over each pair of inputs, the others held at the optimum "
                          "(panel titles), coloured in the objective's own units (log colour scale for the "
                          "objectives fitted on log scale); red dashed: the threshold contour where it crosses the "
                          "slice (the title says otherwise whether it is met everywhere or nowhere); grey hatched: "
                          "noise-dominated or poorly predicted surfaces; grey dots: all runs projected onto the "
                          "slice; white ring: optimum (filled = feasible)."),
               lambda c: _has(c, (3, 4)), draw_slices),
    FigureSpec("fig_profiles", "Profiles through the optimum",
               lambda c: (f"Kriging mean and +-{BAND:g} std band along each input, the others at the optimum, "
                          "one colour per resolution; dashed: threshold; vertical lines: optimum and standard "
                          "point."),
               lambda c: _has(c, (3, 4)), draw_profiles),
    FigureSpec("fig4_filter_slices", "Filter result on the slices (report Fig. 4)",
               lambda c: ("Green: feasible at every resolution on each slice through the optimum; one row per "
                          f"policy ({_POLICY_TEXT})."),
               lambda c: _has(c, (3, 4)), draw_slice_filter),
    FigureSpec("fig_p_feasible_slices", "P(feasible) on the slices",
               lambda c: ("Minimum over resolutions of P(feasible) on each slice through the optimum (primary "
                          "policy); labelled contours at 0.05, 0.5 and 0.95; white ring: optimum."),
               lambda c: _has(c, (3, 4)), draw_slice_p),
)
