"""``surrogates.pkl``: the fitted surfaces and classifiers of a study per policy and resolution, with what
``predict`` and re-filtering need (grid, inputs, thresholds, primary policy, score, rule, optima)."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

from mps_opt.study.axes import axis_to_dict

__all__ = ["SURROGATES_NAME", "save_surrogates", "load_surrogates"]

SURROGATES_NAME = "surrogates.pkl"


def save_surrogates(analysis: Any, run_dir: str | Path, name: str = SURROGATES_NAME) -> Path:
    """Pickle the fitted surfaces and classifiers per policy and resolution as ``name``, with the grid, the
    study's inputs (name, key, range, log, domain, default: what ``predict`` checks a point against), the
    thresholds, primary policy, score, rule and each policy's optimum."""
    study = analysis.study
    payload = {"grid": analysis.grid, "thresholds": dict(analysis.thresholds),
               "primary": analysis.primary, "score": study.select.score, "rule": study.select.rule,
               "study": study.name, "names": list(study.inputs),
               "inputs": [axis_to_dict(a) for a in study.axes],
               "optima": {p: dict(res.optimum) for p, res in analysis.policies.items()},
               "policies": {p: {"surfaces": {r: dict(by) for r, by in res.surfaces.items()},
                                "stability": dict(res.stability)}
                            for p, res in analysis.policies.items()}}
    path = Path(run_dir) / name
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(pickle.dumps(payload))
    tmp.replace(path)
    return path


def load_surrogates(run_dir: str | Path, name: str = SURROGATES_NAME) -> dict[str, Any]:
    """The dict written by ``save_surrogates`` (trusted local file: it is a pickle)."""
    return pickle.loads((Path(run_dir) / name).read_bytes())
