"""Does the coarse resolution pay as a low-fidelity level? Fine-only Kriging against a linear autoregressive
co-Kriging, on a finished two-resolution study whose points are the same at both resolutions.

    python benchmarks/multi_fidelity.py STUDY_DIR [--fine-counts 10,15,20] [--json out.json]

The model (Kennedy & O'Hagan 2000, in the recursive form of Le Gratiet & Garnier 2014): in each objective's
fitted space (log for log surfaces), fine(x) = rho * coarse(x) + delta(x), with coarse(x) the GP fitted to every
coarse run, rho the least-squares slope of the fine runs on the coarse mean at their points, and delta(x) a GP of
the fine residuals (the study's kernel: scaled Matern 5/2 + white noise). Against it: the study's own surface
fitted to the same fine runs alone. Each uses only n_f of the fine runs (a maximin subset of the design's points,
nested in the coarse design, as a multi-fidelity design would be), for each n_f of --fine-counts.
Measured per n_f, on the study's evaluation grid: the fine-resolution feasible region's IoU against the region of
the fine-only fit to all fine runs (the reference: the study's own answer), and Q2 on the study's held-out fine
runs for each thresholded objective. It pays when co-Kriging at n_f reaches the IoU (and Q2) that fine-only needs
more fine runs for."""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from mps_opt import SOLVER_VERSION
from mps_opt.analysis.select import grid_points
from mps_opt.analysis.study_analysis import make_grid
from mps_opt.analysis.surrogate import SurfaceSpec, fit_surface
from mps_opt.runs.results import gather_results
from mps_opt.runs.store import RunStore
from mps_opt.study.criteria import parse_thresholds
from mps_opt.study.definition import load_study
from mps_opt.study.designs import maximin_subset
from mps_opt.study.holdout import expand_holdout


def _q2(y: np.ndarray, pred: np.ndarray) -> float:
    ok = np.isfinite(y) & np.isfinite(pred)
    y, pred = y[ok], pred[ok]
    ss = ((y - y.mean()) ** 2).sum()
    return float(1.0 - ((y - pred) ** 2).sum() / ss) if len(y) > 1 and ss > 0 else float("nan")


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


class CoKriging:
    """fine = rho * coarse_mean + delta, in the fitted space of one objective (latent mean only)."""

    def __init__(self, coarse, X_f: np.ndarray, z_f: np.ndarray, spec: SurfaceSpec, space, restarts: int):
        self.coarse = coarse
        m_c = coarse.predict_latent(X_f)[0]
        A = np.column_stack([m_c, np.ones_like(m_c)])
        (self.rho, _), *_ = np.linalg.lstsq(A, z_f, rcond=None)
        resid = z_f - self.rho * m_c
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.delta = fit_surface(X_f, resid, SurfaceSpec(spec.objective + "_delta"), n_restarts=restarts,
                                     space=space)

    def predict_latent(self, X: np.ndarray) -> np.ndarray:
        return self.rho * self.coarse.predict_latent(X)[0] + self.delta.predict_latent(X)[0]


def _fit(X, y, bad, obj_name, study):
    obj = study.surrogate.objectives[obj_name]
    spec = SurfaceSpec(obj_name, log=obj.log, clip=obj.clip, diverged_policy="clip")
    y = np.where(bad, obj.clip if obj.clip is not None else np.nan, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit_surface(X, y, spec, diverged=bad, n_restarts=study.surrogate.restarts, space=study.space), spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study_dir", type=Path)
    ap.add_argument("--fine-counts", default="10,15,20")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    study = load_study(args.study_dir / "config.toml")
    if len(study.dh) != 2:
        ap.error(f"{args.study_dir}: the study has {len(study.dh)} resolution(s); this needs two")
    fine_dh, coarse_dh = min(study.dh), max(study.dh)
    df = pd.read_parquet(args.study_dir / "results.parquet")
    df = df[df["status"].isin(("ok", "diverged"))]
    inputs = list(study.inputs)
    coarse, fine = df[np.isclose(df["dh"], coarse_dh)], df[np.isclose(df["dh"], fine_dh)]
    fine = fine.merge(coarse[inputs], on=inputs)  # nested: fine points that also ran coarse
    held = gather_results(expand_holdout(study), RunStore(args.study_dir), SOLVER_VERSION)
    held = held[(held["status"] == "ok") & np.isclose(held["dh"], fine_dh)]
    thresholds = parse_thresholds(study.filter)
    grid = grid_points(make_grid(study))  # the study's evaluation grid (101 x 101 over the ranges)

    def region(models: dict) -> np.ndarray:
        mask = np.ones(len(grid), bool)
        for t in thresholds:
            model, spec = models[t.objective]
            z = model.predict_latent(grid)
            z = z[0] if isinstance(z, tuple) else z
            zt = float(spec.to_latent(t.value))
            mask &= (z < zt) if t.op == "<" else (z > zt)
        return mask

    try:
        counts = [int(v) for v in args.fine_counts.split(",")]
    except ValueError:
        ap.error(f"--fine-counts {args.fine_counts!r}: expected whole numbers separated by commas")
    if any(not 3 <= n <= len(fine) for n in counts):
        ap.error(f"--fine-counts {args.fine_counts}: each count in 3..{len(fine)} (the study's nested fine runs)")
    Xc, Xf_all = coarse[inputs].to_numpy(float), fine[inputs].to_numpy(float)
    bad_c, bad_f = (coarse["status"] != "ok").to_numpy(), (fine["status"] != "ok").to_numpy()
    coarse_fits = {t.objective: _fit(Xc, coarse[t.objective].to_numpy(float), bad_c, t.objective, study)
                   for t in thresholds}
    ref = region({t.objective: _fit(Xf_all, fine[t.objective].to_numpy(float), bad_f, t.objective, study)
                  for t in thresholds})
    unit = study.space.to_unit(Xf_all)
    out = {"dir": str(args.study_dir), "coarse_dh": coarse_dh, "fine_dh": fine_dh, "coarse_runs": len(coarse),
           "fine_runs": len(fine), "held_out_fine": len(held), "reference_feasible_share": float(ref.mean()),
           "rows": []}
    print(f"{args.study_dir}: coarse d/h {coarse_dh} ({len(coarse)} runs), fine d/h {fine_dh} ({len(fine)} runs, "
          f"{len(held)} held out); reference: the fine-only fit to all {len(fine)} fine runs, feasible "
          f"{100 * ref.mean():.1f} % of the square")
    print("n_f | model | IoU with the reference | held-out Q2 " + " / ".join(t.objective for t in thresholds))
    for n_f in counts:
        pick = maximin_subset(unit, n_f)
        Xf = Xf_all[pick]
        for model_name in ("fine-only", "co-Kriging"):
            models, q2s = {}, []
            for t in thresholds:
                yf = fine[t.objective].to_numpy(float)[pick]
                surf, spec = _fit(Xf, yf, bad_f[pick], t.objective, study)
                if model_name == "co-Kriging":
                    model = CoKriging(coarse_fits[t.objective][0], Xf, surf.y_fit, spec, study.space,
                                      study.surrogate.restarts)  # clip policy: every fine run is used
                else:
                    model = surf
                models[t.objective] = (model, spec)
                if len(held):
                    z = model.predict_latent(held[inputs].to_numpy(float))
                    z = z[0] if isinstance(z, tuple) else z
                    q2s.append(_q2(spec.to_latent(held[t.objective].to_numpy(float)), z))
            r = region(models)
            row = {"n_fine": n_f, "model": model_name, "iou": _iou(r, ref), "feasible_share": float(r.mean()),
                   "heldout_q2": dict(zip([t.objective for t in thresholds], q2s))}
            if model_name == "co-Kriging":
                row["rho"] = {t.objective: float(models[t.objective][0].rho) for t in thresholds}
            out["rows"].append(row)
            print(f"{n_f:3d} | {model_name:10s} | {row['iou']:.2f} (feasible {100 * r.mean():.1f} %) | "
                  + " / ".join(f"{q:.2f}" for q in q2s)
                  + (f" | rho {', '.join(f'{v:.2f}' for v in row['rho'].values())}" if "rho" in row else ""))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
