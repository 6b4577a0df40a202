"""The analysis' tables: LOO diagnostics per surface, the standard point's records, the Pareto runs."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.analysis.select import pareto_front
from mps_opt.analysis.rows import METRICS, Resolution, rows_of
from mps_opt.study.definition import Study

__all__ = ["diagnostics", "trust_notes", "standard_records", "pareto_runs", "NOISE_DOMINATED", "POOR_Q2"]


NOISE_DOMINATED = 0.5
"""A surface whose fitted white noise is more than this share of its variance is called noise-dominated."""
POOR_Q2 = 0.5
"""Below this leave-one-out Q2 a surface is called poorly predicted: its boundary and minimum are weak evidence."""


def trust_notes(diag: pd.DataFrame) -> list[str]:
    """Surfaces whose minimum is weak evidence: noise-dominated (noise share > NOISE_DOMINATED) or poorly
    predicted (leave-one-out Q2 < POOR_Q2)."""
    notes = []
    for _, r in diag.iterrows():
        why = []
        if r["noise_share"] > NOISE_DOMINATED:
            why.append(f"noise-dominated (noise share {r['noise_share']:.2f})")
        if r["q2"] < POOR_Q2:
            why.append(f"poorly predicted (Q2 {r['q2']:.2f})")
        if why:
            notes.append(f"{r['policy']} {r['resolution']} {r['objective']}: {' and '.join(why)}")
    return notes


def diagnostics(policies: Mapping[str, Any]) -> tuple[pd.DataFrame, list[str]]:
    """LOO Q2 / RMSE, hyperparameters and bound hits per surface; warnings for bound hits."""
    rows, notes = [], []
    for policy, result in policies.items():
        for res, by in result.surfaces.items():
            for name, s in by.items():
                hits = s.bounds_hit
                ls = s.length_scales
                rows.append({"policy": policy, "resolution": res, "objective": name,
                             "log": s.spec.log, "n_used": int(s.used.sum()),
                             "n_diverged": int(s.diverged.sum()), "q2": s.q2, "rmse": s.rmse,
                             **{f"length_scale_{k}": v for k, v in ls.items()},
                             "noise": s.noise_level, "noise_share": s.noise_share,
                             "bounds_hit": ", ".join(hits)})
                if hits:
                    notes.append(f"{policy} {res} {name}: hyperparameter(s) on a bound: {', '.join(hits)}")
    if any(r["bounds_hit"] for r in rows):
        notes.append("(a length-scale on its upper bound means the objective is flat along that input, on "
                     "its lower bound that it varies faster than the sampling resolves, i.e. noise-like)")
    return pd.DataFrame(rows), notes


def standard_records(df: pd.DataFrame, study: Study, res_list: Sequence[Resolution]) -> dict[str, dict[str, Any]]:
    """Records at the study's standard point (the scene's default values of the axes, e.g. beta = gamma = 1:
    standard MPS) per resolution; absent if that point is not in the design."""
    out: dict[str, dict[str, Any]] = {}
    standard = study.standard
    if standard is None:
        return out
    for res in res_list:
        rows = rows_of(df, res)
        at = np.ones(len(rows), dtype=bool)
        for name, value in standard.items():
            at &= np.isclose(rows[name].to_numpy(float), value, rtol=1e-9, atol=0.0)
        rows = rows[at]
        if rows.empty:
            continue
        row = rows.iloc[0]
        out[res.label] = {"status": row["status"], "key": row["key"],
                          "metrics": {m: _finite(row[m]) for m in METRICS if m in row.index}}
    return out


def _finite(value: Any) -> float | None:
    """A JSON-safe float (NaN / inf -> None)."""
    value = float(value)
    return value if math.isfinite(value) else None


def pareto_runs(df: pd.DataFrame, study: Study, res_list: Sequence[Resolution]) -> pd.DataFrame:
    """Non-dominated ok runs per resolution over the study's Pareto objectives."""
    senses = {k: v for k, v in study.select.pareto.items() if k in df.columns}
    frames = []
    for res in res_list:
        rows = rows_of(df, res)
        if rows.empty or not senses:
            continue
        front = rows[pareto_front(rows, senses)]
        frames.append(front.assign(resolution=res.label))
    score = study.select.score
    cols = ["resolution", *study.inputs, *senses, *([score] if score not in senses else []), "timings.wall_s"]
    if not frames:
        return pd.DataFrame(columns=cols)
    table = pd.concat(frames, ignore_index=True)
    table = table[[c for c in cols if c in table.columns]]
    return table.sort_values(["resolution", score if score in table.columns else study.inputs[0]])


