"""Held-out validation: the surfaces against runs they were not fitted on (mps_opt.study.holdout).

Per resolution and objective, each held-out run that finished ok is compared with the surface's predictive
distribution for a new run at that point: the GP mean and a standard deviation that includes the fitted white
noise (a new run scatters like the fitted ones), in the surface's fitted space (log space for log surfaces),
the observation clipped as the fit clipped it. Covered = inside the central 95 % band. The pooled coverage
over objectives and resolutions is the check: a calibrated model covers ~95 %; the goal is 85-100 % (with
>= 60 predictions a correct model falls below 85 % with probability < 0.1 %). Errors are in objective units.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from mps_opt.analysis.rows import Resolution, rows_of
from mps_opt.analysis.surrogate import prepare_targets

__all__ = ["holdout_check", "COVERAGE_GOAL", "BAND"]

BAND = 0.95
COVERAGE_GOAL = (0.85, 1.0)


def holdout_check(holdout: pd.DataFrame, res_list, surfaces: Mapping[str, Mapping[str, Any]],
                  inputs) -> dict[str, Any] | None:
    """Coverage and errors of every surface on the held-out runs; None without held-out runs.

    Returns {"pooled": {"n", "covered", "coverage", "goal", "meets_goal"}, "objectives": {name: {"n",
    "coverage", "rmse", "median_abs_rel_error"}}, "rows": [per run and objective: resolution, inputs,
    observed, predicted, lo, hi, covered], "runs": held-out runs, "ok": of them ok}."""
    if holdout is None or holdout.empty:
        return None
    z = float(stats.norm.ppf(0.5 + BAND / 2.0))
    rows = []
    for res in res_list:
        by = surfaces.get(res.label if isinstance(res, Resolution) else res, {})
        sub = rows_of(holdout, res) if isinstance(res, Resolution) else holdout
        sub = sub[sub["status"] == "ok"]
        if sub.empty:
            continue
        X = sub[list(inputs)].to_numpy(float)
        for name, s in by.items():
            if name not in sub:
                continue
            y = sub[name].to_numpy(float)
            good = np.isfinite(y)
            if not good.any():
                continue
            mu, sd = s.predict_latent(X[good])
            _, obs = prepare_targets(y[good], np.zeros(int(good.sum()), bool), s.spec)  # as the fit saw runs
            lo, hi = mu - z * sd, mu + z * sd
            pred = s.spec.from_latent(mu)
            for k in range(good.sum()):
                rows.append({"resolution": res.label, **{n: float(v) for n, v in zip(inputs, X[good][k])},
                             "objective": name, "observed": float(y[good][k]), "predicted": float(pred[k]),
                             "lo": float(s.spec.from_latent(lo[k])), "hi": float(s.spec.from_latent(hi[k])),
                             "covered": bool(lo[k] <= obs[k] <= hi[k])})
    if not rows:
        return {"pooled": {"n": 0, "covered": 0, "coverage": float("nan"), "goal": list(COVERAGE_GOAL),
                           "meets_goal": False}, "objectives": {}, "rows": [], "runs": int(len(holdout)),
                "ok": int((holdout["status"] == "ok").sum())}
    t = pd.DataFrame(rows)
    per = {}
    for name, g in t.groupby("objective", sort=False):
        err = g["predicted"] - g["observed"]
        rel = np.abs(err) / np.abs(g["observed"]).replace(0.0, np.nan)
        per[name] = {"n": int(len(g)), "coverage": float(g["covered"].mean()),
                     "rmse": float(np.sqrt(np.mean(err**2))), "median_abs_rel_error": float(np.nanmedian(rel))}
    cov = float(t["covered"].mean())
    return {"pooled": {"n": int(len(t)), "covered": int(t["covered"].sum()), "coverage": cov,
                       "goal": list(COVERAGE_GOAL), "meets_goal": COVERAGE_GOAL[0] <= cov <= COVERAGE_GOAL[1]},
            "objectives": per, "rows": rows, "runs": int(len(holdout)), "ok": int((holdout["status"] == "ok").sum())}
