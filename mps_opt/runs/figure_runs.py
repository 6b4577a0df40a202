"""Figure re-runs: the study's standard point (the scene's default values of its inputs, e.g. standard MPS
beta = gamma = 1; none if they lie outside the study's ranges) and the chosen optimum at the study's finest
resolution, written as full run directories (record.json, timeseries.csv, VTU snapshots) under
``<run dir>/figure-runs/<name>-<key>/`` for the pressure-profile and probe time-series figures.

A figure run whose record.json exists is reused; these runs are counted apart from the design runs. Figure
runs sample their metrics after every time step (FIGURE_SAMPLE_INTERVAL), so the probe pressure series of the
Fig. 6 re-runs is not aliased by the design runs' sampling interval (0.01 s at h = 0.1 m, several time steps).
"""

from __future__ import annotations

import json
import logging
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.runs.store import run_key
from mps_opt.study.definition import Study, run_config

__all__ = ["FIGURE_DIR", "FigureRun", "plan_figure_runs", "run_figure_runs", "figure_run",
           "load_figure_run", "OPTIMUM_DECIMALS", "FIGURE_SAMPLE_INTERVAL"]

FIGURE_DIR = "figure-runs"
log = logging.getLogger(__name__)
OPTIMUM_DECIMALS = 3
"""The optimum is re-run rounded to this many decimals per unit of each axis' domain width, e.g. (beta, gamma)
to 0.001 (the grid step is ~0.01); on a log axis to 4 significant digits (Axis.round)."""
FIGURE_SAMPLE_INTERVAL = 1e-6
"""run.sample_interval (s) of the figure runs: below any time step, and the run loop samples at most once a step,
so they are sampled after every time step."""


@dataclass(frozen=True)
class FigureRun:
    """One planned re-run: its name (standard / optimum), labels, resolved config and directory."""

    name: str
    labels: Mapping[str, float]
    run_config: Mapping[str, Any]
    path: Path

    @property
    def done(self) -> bool:
        """True when the run directory holds a record (the run finished)."""
        return (self.path / "record.json").is_file()


def plan_figure_runs(study: Study, run_dir: Path, optimum: Mapping[str, Any] | None,
                     finest: tuple[int, float], solver_version: str) -> list[FigureRun]:
    """The standard point (if the study has one) and (if any) the optimum at the finest (dim, dh), both sampled
    after every time step (FIGURE_SAMPLE_INTERVAL)."""
    dim, dh = finest
    points = []
    if study.standard is not None:
        points.append(("standard", dict(study.standard)))
    if optimum is not None:
        points.append(("optimum", {a.name: a.round(float(optimum[a.name])) for a in study.axes}))
    plan = []
    for name, point in points:
        cfg = run_config(study, point, dh, dim if study.dims is not None else None)
        cfg["run"] = {**cfg["run"], "sample_interval": FIGURE_SAMPLE_INTERVAL}
        key = run_key(cfg, solver_version)
        plan.append(FigureRun(name, {**point, "dh": dh, "dim": dim}, cfg, run_dir / FIGURE_DIR / f"{name}-{key}"))
    return plan


def figure_run(run_config: dict, out_dir: str) -> str:
    """Worker entry point: simulate one config into ``out_dir``; returns the run's status."""
    from mps_opt.config import from_dict
    from mps_opt.run import simulate

    return simulate(from_dict(run_config), out_dir).status


def run_figure_runs(plan: Sequence[FigureRun], executor: Executor) -> dict[str, int]:
    """Run the planned figure runs that have no record yet; returns total / computed / reused / missing.

    A figure run that raises is logged and counted as missing: the report is still written.
    """
    todo = [r for r in plan if not r.done]
    futures = {executor.submit(figure_run, dict(r.run_config), str(r.path)): r for r in todo}
    missing = 0
    for future, run in futures.items():
        try:
            future.result()
        except Exception as exc:  # noqa: BLE001 - the design results must still be reported
            log.error("figure run %s (%s) failed: %s: %s", run.name, run.path, type(exc).__name__, exc)
            missing += 1
    return {"total": len(plan), "computed": len(todo) - missing, "reused": len(plan) - len(todo),
            "missing": missing}


def _last_snapshot(run_path: Path) -> Path | None:
    """The last VTU of the run (from run.pvd, else the last snapshots/*.vtu by name)."""
    pvd = run_path / "run.pvd"
    if pvd.is_file():
        entries = [(float(d.get("timestep", "nan")), d.get("file", ""))
                   for d in ET.parse(pvd).getroot().iter("DataSet")]
        if entries:
            return run_path / max(entries)[1]
    vtus = sorted((run_path / "snapshots").glob("*.vtu"))
    return vtus[-1] if vtus else None


def load_figure_run(run: FigureRun) -> dict[str, Any] | None:
    """Record, time series and last snapshot (positions, pressure, type) of a finished figure run."""
    from mps_opt.io.vtk import read_vtu

    if not run.done:
        return None
    record = json.loads((run.path / "record.json").read_text(encoding="utf-8"))
    ts_path = run.path / "timeseries.csv"
    series = pd.read_csv(ts_path) if ts_path.is_file() else pd.DataFrame()
    snap = _last_snapshot(run.path)
    snapshot = None
    if snap is not None and snap.is_file():
        pos, fields = read_vtu(snap)
        snapshot = {"path": snap, "pos": np.asarray(pos), "pressure": np.asarray(fields["pressure"]),
                    "type": np.asarray(fields["type"])}
    return {"name": run.name, "labels": dict(run.labels), "record": record, "series": series,
            "snapshot": snapshot, "path": run.path}
