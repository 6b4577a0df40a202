"""The rows of a study's results table by particle resolution: the resolutions present, the runs that ran,
and which runs pass the filter; METRICS are the still-water record metrics the tables show."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mps_opt.analysis.select import parse_thresholds
from mps_opt.study.definition import resolution_label

__all__ = ["METRICS", "USABLE", "Resolution", "resolutions", "rows_of", "passes_filter"]

METRICS = ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct",
           "pressure_scatter_pct", "probe_mean_error_pct")
"""Still-water record metrics shown in tables (max_velocity in units of sqrt(g h), the rest in % or 1)."""
USABLE = ("ok", "diverged", "failed")
"""Statuses of runs that ran (missing / corrupt records are left out of the analysis)."""


@dataclass(frozen=True)
class Resolution:
    """One particle resolution of the study (dimension and d/h) and its display label."""

    label: str
    dim: int
    dh: float


def resolutions(df: pd.DataFrame) -> tuple[Resolution, ...]:
    """Resolutions present in the table, coarse to fine, lower dimension first."""
    pairs = sorted({(int(d), float(h)) for d, h in zip(df["dim"], df["dh"])}, key=lambda p: (p[0], -p[1]))
    mixed = len({d for d, _ in pairs}) > 1
    return tuple(Resolution(resolution_label(d, h, mixed), d, h) for d, h in pairs)


def rows_of(df: pd.DataFrame, res: Resolution) -> pd.DataFrame:
    """Rows of one resolution that ran (status ok, diverged or failed)."""
    sel = (df["dim"] == res.dim) & np.isclose(df["dh"], res.dh) & df["status"].isin(USABLE)
    return df[sel]


def passes_filter(df: pd.DataFrame, thresholds: Mapping[str, str]) -> pd.Series:
    """Per run: status ok and every measured objective meets its threshold."""
    ok = df["status"] == "ok"
    for t in parse_thresholds(thresholds):
        ok &= pd.Series(t.satisfied(df[t.objective].to_numpy(float)), index=df.index)
    return ok.rename("passes")
