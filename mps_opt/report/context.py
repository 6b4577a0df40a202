"""What every figure and the index page are drawn from, and the figure registry's entry type."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from mps_opt.analysis.study_analysis import Analysis

__all__ = ["ReportContext", "FigureSpec", "REPORT_DIR"]

REPORT_DIR = "report"


@dataclass(frozen=True, eq=False)
class ReportContext:
    """The analysed study, its summary and the loaded figure re-runs (name -> data) of one run dir."""

    run_dir: Path
    analysis: Analysis
    summary: Mapping[str, Any]
    figure_data: Mapping[str, Mapping[str, Any]]

    @property
    def report_dir(self) -> Path:
        """Folder of index.md, index.html and the PNGs."""
        return self.run_dir / REPORT_DIR

    @property
    def axes(self) -> tuple[Any, ...]:
        """The study's axes (mps_opt.study.axes.Axis), in column order."""
        return self.analysis.study.axes

    @property
    def n_inputs(self) -> int:
        """Number of study inputs (1-4): which figure family applies."""
        return len(self.analysis.study.axes)

    @property
    def optimum(self) -> Mapping[str, Any] | None:
        """The primary policy's optimum, if surfaces were fitted."""
        main = self.analysis.main
        return main.optimum if main is not None else None


@dataclass(frozen=True)
class FigureSpec:
    """One report figure: PNG file stem, heading, caption, when it applies, and how to draw it."""

    name: str
    title: str
    caption: Callable[[ReportContext], str]
    applies: Callable[[ReportContext], bool]
    draw: Callable[[ReportContext], Figure]
