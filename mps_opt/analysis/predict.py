"""Predictions of a finished study's response surfaces at any point of its input space, without simulating:
mean +- std of every objective and P(feasible) per resolution, from ``surrogates.pkl``.

    from mps_opt.sweep import predict
    predict("sweep-paper", beta=0.5, gamma=0.3)
    python -m mps_opt.sweep predict sweep-paper beta=0.5 gamma=0.3

Every input of the study must be given, by name (``beta``) or run-config key (``source.beta``), inside the
study's range; anything else is refused by name (StudyError) before a surface is evaluated. P(feasible) is
the product of the per-threshold probabilities (times P(stable) under the ``mask`` policy), as the filter
computes it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mps_opt.study.fields import StudyError, suggest

__all__ = ["predict", "check_point", "format_prediction"]

RANGE_RTOL = 1e-9
"""Relative slack (of the range width) on the range ends, for values printed and typed back."""


def check_point(inputs: list[Mapping[str, Any]], params: Mapping[str, Any]) -> dict[str, float]:
    """Axis name -> value of ``params`` (keyed by name or run-config key); StudyError naming the input if one
    is missing, unknown, not a number or outside the study's range."""
    by_key = {i["key"]: i["name"] for i in inputs}
    names = [i["name"] for i in inputs]
    point: dict[str, float] = {}
    for given, raw in params.items():
        name = given if given in names else by_key.get(given)
        if name is None:
            raise StudyError(f"{given}: not an input of this study{suggest(given, names)} (inputs: {', '.join(names)})")
        if name in point:
            raise StudyError(f"{given}: input {name} given twice")
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise StudyError(f"{given} = {raw!r}: not a number") from None
        if not math.isfinite(value):
            raise StudyError(f"{given} = {raw!r}: not a finite number")
        point[name] = value
    for spec in inputs:
        name, (lo, hi) = spec["name"], spec["range"]
        if name not in point:
            raise StudyError(f"{name}: missing; give every input of the study ({', '.join(names)}), e.g. "
                             f"{name}={lo:g}")
        slack = RANGE_RTOL * (hi - lo)
        if not lo - slack <= point[name] <= hi + slack:
            raise StudyError(f"{name} = {point[name]:g}: outside the study's range [{lo:g}, {hi:g}] of {spec['key']}")
    return {n: point[n] for n in names}


def _payload(run_dir: Path) -> dict[str, Any]:
    from mps_opt.analysis.study_analysis import SURROGATES_NAME, load_surrogates

    path = run_dir / SURROGATES_NAME
    if not path.is_file():
        raise StudyError(f"{run_dir}: no {SURROGATES_NAME} (not a study directory, or a study without surfaces; "
                         "run the sweep, or `python -m mps_opt.sweep report DIR`, first)")
    payload = load_surrogates(run_dir)
    if "inputs" not in payload:
        raise StudyError(f"{path} predates named study inputs; rewrite it with "
                         f"`python -m mps_opt.sweep report {run_dir}`")
    return payload


def predict(run_dir: str | Path, *, policy: str | None = None, **params: float) -> dict[str, Any]:
    """Surface predictions at one point of a study directory's input space (no simulation).

    Returns {"study", "policy", "point": {name: value}, "inputs" (the study's axes), "thresholds",
    "resolutions": {label: {"objectives": {name: {"mean", "std"}}, "p_feasible", "p_stable"}},
    "p_feasible_min"} (objective units; for log surfaces the mean is the log-normal median, as in the report). ``policy`` defaults to the study's primary diverged-run policy.
    """
    from mps_opt.analysis.study_analysis import p_at_point

    run_dir = Path(run_dir)
    payload = _payload(run_dir)
    point = check_point(payload["inputs"], params)
    policies = payload["policies"]
    policy = policy or payload["primary"]
    if policy not in policies:
        raise StudyError(f"policy {policy!r}: this study has {', '.join(policies)}{suggest(policy, policies)}")
    values = [point[i["name"]] for i in payload["inputs"]]
    X = np.array([values], dtype=float)
    thresholds = payload["thresholds"]
    out: dict[str, Any] = {}
    for res, by in policies[policy]["surfaces"].items():
        clf = policies[policy]["stability"].get(res)
        objectives = {}
        for name, surface in by.items():
            mean, std = surface.predict(X)
            objectives[name] = {"mean": float(mean[0]), "std": float(std[0])}
        out[res] = {"objectives": objectives, "p_feasible": p_at_point(by, clf, thresholds, values),
                    "p_stable": None if clf is None else float(np.ravel(clf.predict_proba_stable(X))[0])}
    return {"study": payload.get("study"), "policy": policy, "point": point, "inputs": list(payload["inputs"]),
            "thresholds": dict(thresholds),
            "resolutions": out, "p_feasible_min": min((r["p_feasible"] for r in out.values()), default=float("nan"))}


def format_prediction(result: Mapping[str, Any]) -> str:
    """The prediction as text: one line per resolution and objective (mean +- std), then P(feasible)."""
    from mps_opt.study.axes import format_value

    fmt = {i["name"]: (i["log"], tuple(i["domain"])) for i in result.get("inputs") or []}
    point = ", ".join(f"{n} = {format_value(v, *fmt[n]) if n in fmt else f'{v:g}'}"
                      for n, v in result["point"].items())
    lines = [f"study {result['study']!r}, policy {result['policy']}: {point}"]
    width = max((len(o) for r in result["resolutions"].values() for o in r["objectives"]), default=10)
    for res, r in result["resolutions"].items():
        for name, o in r["objectives"].items():
            lines.append(f"  {res:<12} {name:<{width}}  {o['mean']:.4g} +- {o['std']:.2g}")
        stable = "" if r["p_stable"] is None else f" (P(stable) {r['p_stable']:.3f})"
        lines.append(f"  {res:<12} {'P(feasible)':<{width}}  {r['p_feasible']:.3f}{stable}")
    lines.append(f"  min P(feasible) over resolutions {result['p_feasible_min']:.3f}; thresholds "
                 + ", ".join(f"{k} {v}" for k, v in result["thresholds"].items()))
    return "\n".join(lines)
