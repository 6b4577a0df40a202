"""Golden answers of stored study records (tests/data/<name>/): the table rebuilt from the records, the
analysis' answer as plain JSON, and a tolerant comparison. The same functions made the golden JSON at the
commit before the any-axes study plumbing (5415876) and re-check it with the current code
(tests/test_sweep_golden.py); regenerate with ``python tests/make_golden.py`` only on purpose.

The table is keyed by the records' own labels (not by re-hashing run configs), so a changed solver version or
config default does not turn the stored records into "missing" ones; rows come in the study's design order
(``expand``), as the sweep gathers them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

DATA = Path(__file__).resolve().parent / "data"
POINTS = np.array([[0.1, 0.1], [0.5, 0.3], [0.91, 0.37], [0.64, 0.15], [1.0, 1.0], [0.33, 0.77]])
"""(beta, gamma) where every surface, classifier and P(feasible) is compared."""
COUNTS = {"runs_total": 0, "runs_reused": 0, "runs_computed": 0, "runs_diverged": 0}
RTOL = 1e-4
"""Relative tolerance of the comparison. The surfaces' length scales are the maximum of a log marginal likelihood
found by scikit-learn's L-BFGS-B to its stopping rule, so they (and what follows from them) are defined only to
about sqrt(ftol) ~ 1e-5 relative: measured on 2026-12-23 with numpy 2.4.6, scipy 1.17.1, scikit-learn 1.9.1 against
the answers made at 5415876, at most 8e-6 on a length scale and 3e-6 on a P(feasible) above 1e-12. 1e-9 held only
while the libraries did not change; a change of the analysis itself moves these numbers by 1e-3 or more."""
ATOL = 1e-12
"""Absolute tolerance: P(feasible) of points deep in the infeasible region (1e-27 and the like) are the tail of a
normal CDF, whose relative value follows every digit of its argument."""


def _labels_key(labels: Mapping[str, Any]) -> tuple:
    return tuple(sorted((k, round(float(v), 12)) for k, v in labels.items()))


def load_table(run_dir: Path, study) -> pd.DataFrame:
    """The results table of the stored records, rows in ``expand(study)`` order."""
    from mps_opt.runs.results import _flatten_dicts, _numeric
    from mps_opt.runs.store import RunStore
    from mps_opt.study.definition import expand

    by_labels = {}
    for path in sorted((run_dir / "records").glob("*.json")):
        record = json.loads(path.read_text())
        by_labels[_labels_key(record["sweep"]["labels"])] = path.stem
    designs = [{"key": by_labels[_labels_key(d["labels"])], "labels": d["labels"]} for d in expand(study)]
    store = RunStore(run_dir, create=False)
    df = _numeric(_flatten_dicts(store.gather(designs)))
    wall = [(store.read(k).get("sweep") or {}).get("wall_s", np.nan) for k in df["key"]]
    return df.assign(sweep_wall_s=np.asarray(wall, dtype=float))


def _plain(obj: Any) -> Any:
    from mps_opt.analysis.summary import jsonable

    return json.loads(json.dumps(jsonable(obj), allow_nan=False))


def answer(analysis) -> dict[str, Any]:
    """What the study answers, as plain JSON: optimum, P(feasible), areas, predictions, Q2, Pareto, summary."""
    from mps_opt.analysis.select import p_feasible
    from mps_opt.analysis.summary import build_summary

    grid = (POINTS[:, :1], POINTS[:, 1:])
    out: dict[str, Any] = {"resolutions": [r.label for r in analysis.resolutions], "policies": {}}
    for name, res in analysis.policies.items():
        pol: dict[str, Any] = {"optimum": dict(res.optimum), "optimum_p": dict(res.optimum_p),
                               "optimum_metrics": {r: dict(m) for r, m in res.optimum_metrics.items()},
                               "areas": dict(res.areas), "mask_nodes": {}, "surfaces": {}, "stability": {},
                               "p_feasible": {}, "intersection_nodes": int(np.sum(res.intersection))}
        for r, by in res.surfaces.items():
            pol["mask_nodes"][r] = int(np.sum(res.masks[r]))
            for o, s in by.items():
                mean, std = s.predict(POINTS)
                pol["surfaces"][f"{r} {o}"] = {
                    "mean": mean.tolist(), "std": std.tolist(), "q2": s.q2, "rmse": s.rmse,
                    "length_scales": dict(s.length_scales), "noise": s.noise_level,
                    "bounds_hit": list(s.bounds_hit), "n_used": int(s.used.sum())}
            clf = res.stability[r]
            if clf is not None:
                pol["stability"][r] = np.asarray(clf.predict_proba_stable(POINTS)).tolist()
            pol["p_feasible"][r] = np.asarray(
                p_feasible(by, analysis.thresholds, grid, p_stable=clf)).ravel().tolist()
        out["policies"][name] = pol
    out["standard"] = dict(analysis.standard)
    out["pareto"] = analysis.pareto[["resolution", "beta", "gamma"]].values.tolist()
    out["diagnostics"] = analysis.diagnostics.drop(columns=[], errors="ignore").to_dict("records")
    summary = build_summary(analysis, COUNTS, {"total": 0, "computed": 0, "reused": 0, "missing": 0}, {}, 0.0)
    out["summary"] = {k: v for k, v in summary.items() if k != "wall_s"}
    return _plain(out)


def compare(expected: Any, actual: Any, where: str = "$", rtol: float = RTOL) -> list[str]:
    """Differences between two plain-JSON answers: keys of ``expected`` must be in ``actual`` (extra keys in
    ``actual`` are allowed), floats equal to ``rtol`` relative or ATOL absolute, the rest exactly."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return [f"{where}: expected an object, got {actual!r}"]
        out = []
        for k, v in expected.items():
            if k not in actual:
                out.append(f"{where}.{k}: missing")
            else:
                out += compare(v, actual[k], f"{where}.{k}", rtol)
        return out
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{where}: expected a list of {len(expected)}, got {actual!r}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual)) for d in compare(e, a, f"{where}[{i}]", rtol)]
    if isinstance(expected, float) and not isinstance(expected, bool) and isinstance(actual, (int, float)):
        if math.isclose(expected, float(actual), rel_tol=rtol, abs_tol=ATOL):
            return []
        return [f"{where}: {expected!r} != {actual!r}"]
    return [] if expected == actual and type(expected) is type(actual) else [f"{where}: {expected!r} != {actual!r}"]
