"""summary.json of a study: its inputs and design, run counts, the optimum (surface predictions per
resolution), the standard point's records, surface Q2, feasible areas per policy, warnings and wall time.
JSON-safe (NaN -> null)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mps_opt.analysis.optimum_region import region_summary
from mps_opt.analysis.tables import trust_notes
from mps_opt.analysis.study_analysis import Analysis
from mps_opt.study.axes import axis_to_dict

__all__ = ["SUMMARY_NAME", "build_summary", "write_summary", "read_summary", "jsonable"]

SUMMARY_NAME = "summary.json"


def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy to Python, NaN / inf to None, tuples to lists, Paths to str."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _source_name(study: Any) -> str | None:
    """The source term the study's runs use (from its fixed overrides and the scene's default)."""
    from mps_opt.study.definition import run_config

    if not study.points:
        return None
    return run_config(study, study.points[0], study.dh[0], study.dims[0] if study.dims else None)["source"]["name"]


def _optimum(analysis: Analysis, figure_metrics: Mapping[str, Any] | None) -> dict[str, Any] | None:
    main = analysis.main
    if main is None:
        return None
    return {**main.optimum, "policy": main.policy, "p_feasible_by_resolution": dict(main.optimum_p),
            "metrics": {r: dict(m) for r, m in main.optimum_metrics.items()},
            "figure_run": figure_metrics}


def build_summary(analysis: Analysis, counts: Mapping[str, int], figure_runs: Mapping[str, int],
                  figure_metrics: Mapping[str, Mapping[str, Any]], wall_s: float,
                  extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The summary dict; ``counts`` are design-run counts, ``figure_runs`` the re-runs' counts."""
    study = analysis.study
    main = analysis.main
    q2 = {p: {r: {o: s.q2 for o, s in by.items()} for r, by in res.surfaces.items()}
          for p, res in analysis.policies.items()}
    rmse = {p: {r: {o: s.rmse for o, s in by.items()} for r, by in res.surfaces.items()}
            for p, res in analysis.policies.items()}
    summary = {
        "study": study.name,
        "description": study.description,
        "inputs": [axis_to_dict(a) for a in study.axes],
        "source_name": _source_name(study),
        "design": {"kind": study.design, "points": len(study.points), "size": study.design_size,
                   "seed": study.seed},
        "standard_point": study.standard,
        "resolutions": [r.label for r in analysis.resolutions],
        "runs_total": counts["runs_total"],
        "runs_reused": counts["runs_reused"],
        "runs_computed": counts["runs_computed"],
        "runs_missing": counts.get("runs_missing", 0),
        "runs_diverged": counts["runs_diverged"],
        "runs_failed": counts.get("runs_failed", 0),
        "holdout_runs": dict(counts.get("holdout_runs") or {}),
        "figure_runs": dict(figure_runs),
        "thresholds": dict(analysis.thresholds),
        "max_velocity_unit": "sqrt(g h)",
        "policy": analysis.primary if main is not None else None,
        "optimum": _optimum(analysis, figure_metrics.get("optimum")),
        "optimum_by_policy": {p: {**res.optimum, "p_feasible_by_resolution": dict(res.optimum_p)}
                              for p, res in analysis.policies.items()},
        "standard": {r: dict(v) for r, v in analysis.standard.items()},
        "standard_figure_run": figure_metrics.get("standard"),
        "surface_q2": q2 if main is None else q2[main.policy],
        "surface_q2_by_policy": q2,
        "surface_rmse_by_policy": rmse,
        "feasible_area": dict(main.areas) if main is not None else {},
        "feasible_area_by_policy": {p: dict(res.areas) for p, res in analysis.policies.items()},
        "filter_binding": analysis.binding,
        "optimum_region": region_summary(analysis.region),
        "weak_surfaces": trust_notes(analysis.diagnostics) if not analysis.diagnostics.empty else [],
        "holdout": None if analysis.holdout is None else {k: v for k, v in analysis.holdout.items() if k != "rows"},
        "warnings": list(analysis.warnings),
        "wall_s": wall_s,
        **(extra or {}),
    }
    return jsonable(summary)


def write_summary(summary: Mapping[str, Any], run_dir: str | Path) -> Path:
    """Write ``summary.json`` atomically."""
    path = Path(run_dir) / SUMMARY_NAME
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    """The summary of a study directory."""
    return json.loads((Path(run_dir) / SUMMARY_NAME).read_text(encoding="utf-8"))
