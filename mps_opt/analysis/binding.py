"""Does the filter bind? Per resolution: the share of runs and of the surface that passes every threshold, the
share each threshold alone passes, and which thresholds are active at the optimum (dropping one of them moves
the optimum). A filter that passes nearly everything selects nothing: the optimum is then the score's argmin.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.analysis.rows import Resolution, passes_filter, rows_of
from mps_opt.analysis.select import Grid, area_fraction
from mps_opt.study.criteria import parse_thresholds

__all__ = ["filter_binding", "binding_table"]


def _moved(a: Mapping[str, Any], b: Mapping[str, Any], names: Sequence[str], grid: Grid) -> bool:
    """True when two optima differ by more than half a grid cell along some input."""
    for k, name in enumerate(names):
        axis = np.unique(np.asarray(grid[k]))
        cell = float(np.min(np.diff(axis))) if axis.size > 1 else 0.0
        if abs(float(a[name]) - float(b[name])) > 0.5 * cell + 1e-12:
            return True
    return False


def filter_binding(df: pd.DataFrame, res_list: Sequence[Resolution], policy: Any, thresholds: Mapping[str, str],
                   grid: Grid, names: Sequence[str], refilter) -> dict[str, Any]:
    """``{"resolutions": {label: {runs, runs_feasible, surface_feasible, per_threshold: {objective: share}}},
    "active": [objectives whose removal moves the optimum], "optimum_without": {objective: point}}``.

    ``refilter(thresholds) -> {"optimum": ...}`` re-runs the selection on the same surfaces (no simulation)."""
    parsed = parse_thresholds(thresholds)
    out: dict[str, Any] = {"resolutions": {}, "active": [], "optimum_without": {}}
    for res in res_list:
        rows = rows_of(df, res)
        passes = passes_filter(rows, thresholds) if len(rows) else pd.Series(dtype=bool)
        means = policy.means.get(res.label, {})
        per = {t.objective: (area_fraction(t.satisfied(means[t.objective])) if t.objective in means else float("nan"))
               for t in parsed}
        out["resolutions"][res.label] = {
            "runs": int(len(rows)), "runs_feasible": float(passes.mean()) if len(rows) else float("nan"),
            "surface_feasible": float(policy.areas.get(res.label, float("nan"))), "per_threshold": per}
    for t in parsed:
        reduced = {k: v for k, v in thresholds.items() if k != t.objective}
        opt = refilter(reduced)["optimum"]
        out["optimum_without"][t.objective] = {n: float(opt[n]) for n in names}
        if _moved(opt, policy.optimum, names, grid):
            out["active"].append(t.objective)
    return out


def binding_table(binding: Mapping[str, Any]) -> pd.DataFrame:
    """One row per resolution: runs, feasible share of runs and of the surface, each threshold's own share."""
    rows = []
    for label, r in binding["resolutions"].items():
        rows.append({"resolution": label, "runs": r["runs"], "runs feasible": r["runs_feasible"],
                     "surface feasible": r["surface_feasible"],
                     **{f"{k} alone": v for k, v in r["per_threshold"].items()}})
    return pd.DataFrame(rows)
