"""Study report: PNG figures (matplotlib, Agg canvas), ``report/index.md`` and the same page as
``report/index.html``. Figures come from a registry (``FIGURES``) of per-family modules."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mps_opt.report import profile_figures, region_figures, run_table_figures, slice_figures, surface_figures
from mps_opt.report.context import REPORT_DIR, FigureSpec, ReportContext
from mps_opt.report.html import markdown_to_html
from mps_opt.report.index_page import render_index
from mps_opt.report.style import save

__all__ = ["FIGURES", "REPORT_DIR", "ReportContext", "render_report"]

PAGE_ORDER = ("fig2_compression_vs_gamma", "fig2_compression", "fig_resolutions", "fig3_surfaces", "fig3_curves",
              "fig3_slices", "fig_profiles", "fig4_filter", "fig4_filter_curves", "fig4_filter_slices",
              "fig_p_feasible", "fig_p_feasible_curves", "fig_p_feasible_slices", "fig_optimum_region", "fig5_pressure_profile",
              "fig6_probe_pressure", "fig_loo", "fig_speed_accuracy")
_SPECS = (*run_table_figures.FIGURES, *surface_figures.FIGURES, *slice_figures.FIGURES, *region_figures.FIGURES,
          *profile_figures.FIGURES)
_REGISTERED = {f.name: f for f in _SPECS}
if len(_REGISTERED) != len(_SPECS):
    raise RuntimeError("two report figures share a name")
FIGURES: tuple[FigureSpec, ...] = tuple(sorted(
    _REGISTERED.values(), key=lambda f: PAGE_ORDER.index(f.name) if f.name in PAGE_ORDER else len(PAGE_ORDER)))
"""Report figures in page order (the source report's Figs. 2-6, then diagnostics; unlisted ones last)."""


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def render_report(run_dir: Path, analysis: Any, summary: Mapping[str, Any],
                  figure_data: Mapping[str, Mapping[str, Any]]) -> list[Path]:
    """Draw every applicable figure and write index.md / index.html; returns the written paths."""
    ctx = ReportContext(Path(run_dir), analysis, summary, figure_data)
    ctx.report_dir.mkdir(parents=True, exist_ok=True)
    for old in ctx.report_dir.glob("*.png"):
        old.unlink()
    written, shown = [], []
    for spec in FIGURES:
        if not spec.applies(ctx):
            continue
        path = save(spec.draw(ctx), ctx.report_dir / f"{spec.name}.png")
        written.append(path)
        shown.append((path.name, spec.title, spec.caption(ctx)))
    markdown = render_index(ctx, shown)
    _write(ctx.report_dir / "index.md", markdown)
    _write(ctx.report_dir / "index.html", markdown_to_html(markdown, f"Study {analysis.study.name}"))
    return [*written, ctx.report_dir / "index.md", ctx.report_dir / "index.html"]
