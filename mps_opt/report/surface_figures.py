"""Figures over the plane of a two-input study (e.g. (beta, gamma)): response surfaces (report Fig. 3),
filter result under both diverged-run policies (Fig. 4), P(feasible) maps with 0.05 / 0.5 / 0.95
contours; and the LOO diagnostics of any study. One- and 3-4-input studies: mps_opt.report.slice_figures."""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mps_opt.report.context import FigureSpec, ReportContext
from mps_opt.report.style import display, label_axes, mark_points, new_figure, set_value_ticks
from mps_opt.analysis.select import parse_thresholds
from mps_opt.analysis.study_analysis import rows_of
from mps_opt.analysis.tables import NOISE_DOMINATED, POOR_Q2

__all__ = ["FIGURES", "weak_surface", "draw_field", "threshold_note"]

P_LEVELS = (0.05, 0.5, 0.95)
FEASIBLE_CMAP = ListedColormap(["#d9d9d9", "#74c476"])
THRESHOLD_COLOURS = ("tab:red", "tab:blue", "tab:purple", "tab:orange", "tab:brown")
SURFACE_LEVELS = 21
"""Colour levels of a surface panel (log-spaced for log surfaces)."""


def _has_surfaces(ctx: ReportContext) -> bool:
    return ctx.analysis.main is not None


def _planar(ctx: ReportContext) -> bool:
    return _has_surfaces(ctx) and ctx.n_inputs == 2


def _marks(ax, ctx: ReportContext, optimum, legend: bool = False) -> None:
    mark_points(ax, optimum, legend=legend, axes=ctx.axes, standard=ctx.analysis.study.standard)


def weak_surface(surface: Any) -> str | None:
    """Why a surface's pattern is not to be read as structure, or None: noise-dominated (noise share above
    NOISE_DOMINATED) or poorly predicted (LOO Q2 below POOR_Q2), the trust notes of the index page."""
    share, q2 = float(surface.noise_share), float(surface.q2)
    if share > NOISE_DOMINATED:
        head = "noise-dominated"
    elif q2 < POOR_Q2:
        head = "poorly predicted"
    else:
        return None
    return f"{head}\n(Q² = {q2:.2f}, noise share {share:.2f})"


def threshold_note(t: Any, z: np.ndarray) -> str:
    """Where the threshold ``t`` lies on a panel of values ``z``: dashed inside, else which side it is."""
    name = f"threshold {t.op} {t.value:g}"
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    if lo < t.value < hi:
        return f"{name} (dashed)"
    met = t.satisfied(np.array([lo, hi]))
    return f"{name}: {'met everywhere' if met.all() else 'met nowhere' if not met.any() else 'at the edge'}"


def draw_field(fig: Figure, ax, X: np.ndarray, Y: np.ndarray, z: np.ndarray, name: str, log: bool,
               weak: str | None = None) -> None:
    """Filled contours of ``z`` (objective units) with a colour bar in those units: log-spaced levels and a
    LogNorm for log surfaces, tick labels as plain values. A weak surface (``weak``: the reason) is not
    coloured: the panel is flat grey under a hatch with the reason and the mean's range written on it, so its
    pattern cannot read as structure (its colour bar's place is kept empty, so the panels stay aligned)."""
    z = np.asarray(z, dtype=float)
    if log:
        z = np.maximum(z, 1e-12)
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    if not hi > lo:  # a flat surface: widen the range so the levels are increasing
        lo, hi = (lo / 1.01, hi * 1.01) if log else (lo - (abs(lo) * 0.01 or 1e-12), hi + (abs(hi) * 0.01 or 1e-12))
    norm = LogNorm(lo, hi) if log else Normalize(lo, hi)
    if weak:
        ax.set_facecolor("0.88")
        ax.set_xlim(float(np.nanmin(X)), float(np.nanmax(X)))
        ax.set_ylim(float(np.nanmin(Y)), float(np.nanmax(Y)))
        ax.add_patch(Rectangle((0, 0), 1, 1, transform=ax.transAxes, facecolor="none", edgecolor="0.65",
                               hatch="///", lw=0, zorder=1))
        ax.text(0.5, 0.5, f"{weak}\nsurface mean {float(np.nanmin(z)):.3g} to {float(np.nanmax(z)):.3g}",
                transform=ax.transAxes, ha="center", va="center", fontsize=8.5, zorder=7,
                bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.4", alpha=0.92))
        fig.colorbar(ScalarMappable(norm, "Greys"), ax=ax, shrink=0.85).ax.set_visible(False)
        return
    levels = np.geomspace(lo, hi, SURFACE_LEVELS) if log else np.linspace(lo, hi, SURFACE_LEVELS)
    cs = ax.contourf(X, Y, np.clip(z, lo, hi), levels=levels, norm=norm, cmap="viridis")
    cb = fig.colorbar(cs, ax=ax, shrink=0.85)
    cb.set_label(display(name) + (", log scale" if log else ""), fontsize=8)
    set_value_ticks(cb.ax.yaxis, lo, hi, log)
    cb.ax.tick_params(labelsize=8)


def _threshold_lines(ax, ctx: ReportContext, means: dict, legend: bool, colour: str | None = None,
                     lw: float = 1.2) -> None:
    """Dashed contour of each thresholded objective at its threshold value (where it crosses the panel), in
    ``colour`` or one of THRESHOLD_COLOURS per threshold."""
    B, G = ctx.analysis.grid
    thresholds = parse_thresholds(ctx.analysis.thresholds)
    colours = [colour] * len(thresholds) if colour else itertools.cycle(THRESHOLD_COLOURS)
    for colour, t in zip(colours, thresholds):
        z = means.get(t.objective)
        if z is None or not (np.nanmin(z) < t.value < np.nanmax(z)):
            continue
        ax.contour(B, G, z, levels=[t.value], colors=[colour], linestyles="--", linewidths=lw, zorder=4)
        if legend:
            ax.plot([], [], color=colour, ls="--", label=f"{display(t.objective)} {t.op} {t.value:g}")


def _design_points(ax, ctx: ReportContext, res_label: str) -> None:
    """Sample points: ok as black dots, diverged / failed as red crosses."""
    res = next(r for r in ctx.analysis.resolutions if r.label == res_label)
    rows = rows_of(ctx.analysis.results, res)
    ok = rows["status"] == "ok"
    x, y = ctx.analysis.inputs
    ax.plot(rows.loc[ok, x], rows.loc[ok, y], "k.", ms=3, ls="none", zorder=3)
    if (~ok).any():
        ax.plot(rows.loc[~ok, x], rows.loc[~ok, y], "rx", ms=5, ls="none", label="diverged", zorder=3)


def _thresholds_of(ctx: ReportContext) -> Mapping[str, Any]:
    return {t.objective: t for t in parse_thresholds(ctx.analysis.thresholds)}


def draw_surfaces(ctx: ReportContext) -> Figure:
    """Rows: resolutions; columns: objectives; colour: surface mean in the objective's units (log colour
    scale for log surfaces); dashed: the threshold contour; weak surfaces greyed and hatched."""
    main = ctx.analysis.main
    B, G = ctx.analysis.grid
    objectives = list(ctx.analysis.study.surrogate.objectives)
    thresholds = _thresholds_of(ctx)
    fig, axes = new_figure(len(main.surfaces), len(objectives), panel=(3.7, 3.3))
    for i, (res, by) in enumerate(main.means.items()):
        for j, name in enumerate(objectives):
            ax = axes[i, j]
            z = by.get(name)
            if z is None:
                ax.set_axis_off()
                ax.set_title(f"{res}: {display(name)} not fitted", fontsize=8)
                continue
            s = main.surfaces[res][name]
            draw_field(fig, ax, B, G, z, name, s.spec.log, weak_surface(s))
            _threshold_lines(ax, ctx, {name: z}, legend=False, colour="red", lw=1.8)
            _design_points(ax, ctx, res)
            _marks(ax, ctx, main.optimum)
            t = thresholds.get(name)
            label_axes(ax, f"{res}: {display(name)}" + (f"\n{threshold_note(t, z)}" if t else ""), axes=ctx.axes)
    return fig


def draw_filter(ctx: ReportContext) -> Figure:
    """Rows: policies (primary first); columns: resolutions, then their intersection; one legend below."""
    a = ctx.analysis
    B, G = a.grid
    policies = list(a.policies.values())
    n_res = len(a.resolutions)
    fig, axes = new_figure(len(policies), n_res + 1, panel=(3.3, 3.1))
    for i, pol in enumerate(policies):
        tag = "primary" if pol.policy == a.primary else "comparison"
        for j, res in enumerate([r.label for r in a.resolutions] + ["intersection"]):
            ax = axes[i, j]
            mask = pol.intersection if res == "intersection" else pol.masks[res]
            ax.pcolormesh(B, G, mask.astype(float), cmap=FEASIBLE_CMAP, vmin=0, vmax=1, shading="auto")
            if res != "intersection":
                _threshold_lines(ax, ctx, pol.means[res], legend=True)
                _design_points(ax, ctx, res)
            _marks(ax, ctx, pol.optimum)
            where = "every resolution" if res == "intersection" else res
            label_axes(ax, f"{pol.policy} ({tag}), {where}\nfeasible: {pol.areas[res]:.1%} of the plane",
                       axes=ctx.axes)
    legend = {}  # label -> handle, over every panel (a threshold's contour may cross only some of them)
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    if legend:
        fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncols=min(len(legend), 3),
                   fontsize=8)
    return fig


def draw_p_feasible(ctx: ReportContext) -> Figure:
    """P(feasible) per resolution and its minimum over resolutions (primary policy); labelled contours at
    P_LEVELS, the standard point and a large optimum ring (legend below)."""
    a, main = ctx.analysis, ctx.analysis.main
    B, G = a.grid
    maps = dict(main.p)
    maps["min over resolutions"] = np.min(np.stack(list(main.p.values())), axis=0)
    fig, axes = new_figure(1, len(maps), panel=(3.8, 3.4))
    for k, (ax, (res, p)) in enumerate(zip(axes[0], maps.items())):
        cs = ax.contourf(B, G, p, levels=np.linspace(0, 1, 21), cmap="magma", vmin=0, vmax=1)
        if np.nanmax(p) > min(P_LEVELS) and np.nanmin(p) < max(P_LEVELS):
            lines = ax.contour(B, G, p, levels=list(P_LEVELS), colors=["white", "cyan", "lime"], linewidths=1.4)
            for text in ax.clabel(lines, fmt="%.2f", fontsize=9, inline=True):
                text.set_color("black")
                text.set_bbox(dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        cb = fig.colorbar(cs, ax=ax, shrink=0.85, ticks=np.linspace(0, 1, 6))
        cb.set_label("P(feasible)", fontsize=9)
        _marks(ax, ctx, main.optimum)
        label_axes(ax, f"{main.policy} policy, {res}\nhighest P(feasible) = {np.nanmax(p):.2f}", axes=ctx.axes)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), fontsize=8)
    return fig


def _limits(values: np.ndarray, log: bool) -> tuple[float, float]:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    if log:
        pad = (hi / lo) ** 0.05 if hi > lo else 1.1
        return lo / pad, hi * pad
    pad = 0.05 * (hi - lo or abs(hi) or 1.0)
    return lo - pad, hi + pad


def draw_loo(ctx: ReportContext) -> Figure:
    """Observed vs leave-one-out prediction in the objective's units (log axes for log surfaces, whose fit
    and errors are in ln), primary policy; error bars +-1 LOO std in the fitted space."""
    main = ctx.analysis.main
    objectives = list(ctx.analysis.study.surrogate.objectives)
    fig, axes = new_figure(len(main.surfaces), len(objectives), panel=(3.5, 3.3))
    for i, (res, by) in enumerate(main.surfaces.items()):
        for j, name in enumerate(objectives):
            ax = axes[i, j]
            s = by.get(name)
            if s is None:
                ax.set_axis_off()
                continue
            loo = s.loo()
            log = s.spec.log
            to_obj = s.spec.from_latent
            sd = np.sqrt(loo.variance)
            latent_pred = loo.y_fit - loo.residual
            y, pred = to_obj(loo.y_fit), to_obj(latent_pred)
            err = np.vstack([pred - to_obj(latent_pred - sd), to_obj(latent_pred + sd) - pred])
            lo, hi = _limits(np.concatenate([y, pred]), log)
            ax.plot([lo, hi], [lo, hi], color="grey", lw=0.8)
            ax.errorbar(y, pred, yerr=err, fmt="o", ms=3, lw=0.6, alpha=0.8)
            if log:
                ax.set_xscale("log")
                ax.set_yscale("log")
            ax.set_xlim(lo, hi)
            ax.set_ylim(lo, hi)
            if log:
                set_value_ticks(ax.xaxis, lo, hi, True)
                set_value_ticks(ax.yaxis, lo, hi, True)
            ax.tick_params(labelsize=8)
            ax.set_xlabel(f"observed {display(name)}", fontsize=8)
            ax.set_ylabel(f"LOO predicted {display(name)}", fontsize=8)
            rmse = (f"RMSE {s.rmse:.3g} in ln (a factor {np.exp(s.rmse):.3g})" if log
                    else f"RMSE {s.rmse:.3g}")
            hits = f"\nat a bound: {', '.join(s.bounds_hit)}" if s.bounds_hit else ""
            ax.set_title(f"{res}: Q² = {s.q2:.2f}\n{rmse}{hits}", fontsize=8)
    return fig


_MARKS = ("star: standard point (the scene's defaults); white ring: optimum (filled = feasible, open = no point "
          "passes the filter)")

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig3_surfaces", "Response surfaces (report Fig. 3)",
               lambda c: ("Kriging mean per resolution and objective (primary policy "
                          f"'{c.analysis.primary}'), coloured in the objective's own units (a log colour scale for "
                          "the objectives fitted on log scale); red dashed: the threshold contour, where it crosses "
                          "the panel (the panel title says whether it does, or whether the threshold is met "
                          "everywhere or nowhere); grey hatched panels: surfaces that are noise-dominated (noise "
                          f"share above {NOISE_DOMINATED:g}) or poorly predicted (leave-one-out Q² below {POOR_Q2:g}): "
                          "their pattern is not structure, so they are not coloured (the box gives the range of the "
                          f"surface mean); dots: runs, red crosses: diverged; {_MARKS}."),
               _planar, draw_surfaces),
    FigureSpec("fig4_filter", "Filter result (report Fig. 4)",
               lambda c: ("Green: every surface mean meets its threshold; per resolution and their "
                          "intersection; top row the primary policy, bottom row the other policy "
                          "('clip': diverged runs take the clip value; 'mask': left out, and P(stable) >= 0.5 "
                          "from the divergence classifier is required); dashed: each threshold's contour where it "
                          f"crosses the panel; {_MARKS}."),
               _planar, draw_filter),
    FigureSpec("fig_p_feasible", "P(feasible)",
               lambda c: ("Product of the per-threshold probabilities from the GP posteriors (times P(stable) "
                          "under 'mask'); labelled contours at 0.05, 0.5 and 0.95 where the map crosses them; "
                          f"{_MARKS}."),
               _planar, draw_p_feasible),
    FigureSpec("fig_loo", "Leave-one-out diagnostics",
               lambda c: ("Observed vs leave-one-out predicted value of each run, in the objective's own units; "
                          "objectives fitted on log scale (as ln of the value) on log axes, their RMSE given in ln "
                          "units and as the equivalent factor; error bars: +-1 LOO std of the fitted value; grey: "
                          "observed = predicted."),
               _has_surfaces, draw_loo),
)
