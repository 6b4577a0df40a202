"""A study end to end: design runs -> results.parquet -> surfaces -> figure re-runs -> summary.json ->
report; and the same minus every simulation for ``report DIR`` (re-renders from the stored records).

A study with runs still missing (lost to the executor, corrupt, never run) is analysed from what
exists and its summary says so (``partial``, ``runs_missing``). Such a partial analysis never
replaces a fuller one: if ``results.parquet`` holds more usable runs than the new table, the new
table and surfaces go to ``results.partial.parquet`` / ``surrogates.partial.pkl`` beside the fuller
files (``summary["results_file"]`` / ``["surrogates_file"]`` name what was written); a complete
analysis, or one at least as full, replaces the main files and removes stale partial ones.

An adaptive study (``design = "adaptive"``) runs its design in rounds (mps_opt.sweep.adaptive_run): the
current points, then the batch the surfaces choose, until the design stops; the analysis then covers every
point run, and ``summary["adaptive"]`` records each decision and the stop reason. ``report DIR`` replays
those decisions from the records (the study of ``config.toml``), so it analyses the same points. The
held-out points are those of the initial design, fixed before the first round.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import pandas as pd
import tomli_w

from mps_opt import SOLVER_VERSION
from mps_opt.run import run_record
from mps_opt.analysis.holdout import holdout_check
from mps_opt.analysis.study_analysis import SURROGATES_NAME, USABLE, Analysis, analyse, save_surrogates
from mps_opt.runs.compute_cost import directory_compute_cost
from mps_opt.runs.driver import run_designs
from mps_opt.runs.executors import SerialExecutor
from mps_opt.runs.figure_runs import FigureRun, load_figure_run, plan_figure_runs, run_figure_runs
from mps_opt.runs.pool import LOCAL_KINDS, study_executor
from mps_opt.runs.results import RESULTS_NAME, gather_results
from mps_opt.runs.store import RunStore
from mps_opt.sweep.adaptive_run import drive as drive_adaptive
from mps_opt.study.definition import Study, StudyError, expand, load_study, study_to_dict
from mps_opt.study.holdout import expand_holdout
from mps_opt.analysis.summary import build_summary, write_summary

__all__ = ["SweepOptions", "CONFIG_NAME", "PARTIAL_RESULTS_NAME", "PARTIAL_SURROGATES_NAME", "run_study",
           "report_study", "check_report_dir"]

log = logging.getLogger(__name__)
CONFIG_NAME = "config.toml"
PARTIAL_RESULTS_NAME = "results.partial.parquet"
PARTIAL_SURROGATES_NAME = "surrogates.partial.pkl"
FIGURE_METRICS = ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct",
                  "pressure_scatter_pct")


@dataclass(frozen=True)
class SweepOptions:
    """Where and how to run: output directory, executor kind, workers, dask scheduler, progress."""

    out: Path
    kind: str
    workers: int
    scheduler: str | None = None
    progress: bool | str = True


def write_config(study: Study, run_dir: Path) -> Path:
    """The resolved study (overrides merged) as ``config.toml``; ``report DIR`` reads it back."""
    path = run_dir / CONFIG_NAME
    if path.is_file():
        try:
            previous = load_study(path)
        except ValueError:
            previous = None
        if previous != study:
            log.warning("%s: the study differs from the one run here before; records whose run "
                        "config is unchanged are reused, the rest are computed", path)
    tmp = path.with_name(f".{path.name}.tmp")
    header = (f"# Resolved study {study.name!r} (from {study.source}); solver {SOLVER_VERSION}.\n"
              "# `python -m mps_opt.sweep --study THIS_FILE` reruns it; `... report DIR` re-renders.\n")
    tmp.write_text(header + tomli_w.dumps(study_to_dict(study)), encoding="utf-8")
    tmp.replace(path)
    return path


def _figure_plan(study: Study, run_dir: Path, analysis: Analysis) -> list[FigureRun]:
    if not study.report.figure_runs or not analysis.resolutions:
        return []
    finest = analysis.finest
    optimum = analysis.main.optimum if analysis.main is not None else None
    return plan_figure_runs(study, run_dir, optimum, (finest.dim, finest.dh), SOLVER_VERSION)


def _figure_metrics(plan: list[FigureRun]) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Measured metrics of the finished figure runs, and their loaded data for the report."""
    metrics, data = {}, {}
    for run in plan:
        loaded = load_figure_run(run)
        if loaded is None:
            continue
        data[run.name] = loaded
        rec = loaded["record"]
        metrics[run.name] = {**run.labels, "status": rec.get("status"), "path": str(run.path),
                             "metrics": {m: (rec.get("metrics") or {}).get(m) for m in FIGURE_METRICS}}
    return metrics, data


def _finish(run_dir: Path, counts: Mapping[str, int], figure_counts: Mapping[str, int],
            plan: list[FigureRun], analysis: Analysis, outputs: Mapping[str, Any], t0: float,
            mode: str) -> dict[str, Any]:
    """Summary and report of an analysed study (``outputs``: what ``_analyse`` wrote)."""
    from mps_opt.report import render_report

    fig_metrics, fig_data = _figure_metrics(plan)
    compute = directory_compute_cost(RunStore(run_dir, create=False), [r.path / "record.json" for r in plan],
                                     solver_version=SOLVER_VERSION)
    summary = build_summary(analysis, counts, figure_counts, fig_metrics, time.perf_counter() - t0,
                            extra={"solver_version": SOLVER_VERSION, "mode": mode,
                                   "run_dir": str(run_dir), "compute": compute, **outputs})
    render_report(run_dir, analysis, summary, fig_data)
    if analysis.holdout and analysis.holdout["rows"]:
        pd.DataFrame(analysis.holdout["rows"]).to_csv(run_dir / "report" / "holdout.csv", index=False)
    summary["wall_s"] = time.perf_counter() - t0
    write_summary(summary, run_dir)
    return summary


def _usable_rows(path: Path) -> int:
    """Rows of an existing results table whose run ran (0 if there is none or it is unreadable)."""
    try:
        status = pd.read_parquet(path, columns=["status"])["status"]
    except Exception:  # noqa: BLE001 - absent, truncated, not parquet: nothing to protect
        return 0
    return int(status.isin(USABLE).sum())


def _output_names(run_dir: Path, usable: int, total: int) -> tuple[str, str]:
    """(results, surrogates) file names for a table with ``usable`` of ``total`` runs usable.

    The main names unless the table is partial and the existing results.parquet is fuller.
    """
    if usable < total and _usable_rows(run_dir / RESULTS_NAME) > usable:
        log.warning("%s: only %d of %d runs are usable, fewer than in the existing %s; this partial "
                    "analysis goes to %s and %s", run_dir, usable, total, RESULTS_NAME,
                    PARTIAL_RESULTS_NAME, PARTIAL_SURROGATES_NAME)
        return PARTIAL_RESULTS_NAME, PARTIAL_SURROGATES_NAME
    for stale in (PARTIAL_RESULTS_NAME, PARTIAL_SURROGATES_NAME):
        (run_dir / stale).unlink(missing_ok=True)
    return RESULTS_NAME, SURROGATES_NAME


def _analyse(study: Study, designs: list[dict], store: RunStore, run_dir: Path,
             held: list[dict] | None = None) -> tuple[Analysis, dict[str, Any]]:
    """Gather, write the results table, fit; returns the analysis and what was written where.

    ``held``: the held-out designs (default ``expand_holdout(study)``). StudyError (before writing
    anything) when no design has a usable record.
    """
    df = gather_results(designs, store, SOLVER_VERSION)
    usable = int(df["status"].isin(USABLE).sum())
    if not usable:
        raise StudyError(f"{run_dir}: none of the {len(df)} runs of this study has a usable record "
                         f"(statuses: {', '.join(sorted(set(df['status'])))}); nothing to analyse")
    results_name, surrogates_name = _output_names(run_dir, usable, len(df))
    store.write_parquet(df, results_name)
    analysis = analyse(df, study)
    held = expand_holdout(study) if held is None else held
    if held and analysis.main is not None:
        hdf = gather_results(held, store, SOLVER_VERSION)
        analysis = dataclasses.replace(analysis, holdout=holdout_check(
            hdf, analysis.resolutions, analysis.main.surfaces, study.inputs))
    if analysis.policies:
        save_surrogates(analysis, run_dir, surrogates_name)
    outputs = {"partial": usable < len(df), "results_file": results_name,
               "surrogates_file": surrogates_name if analysis.policies else None}
    return analysis, outputs


def _missing(analysis: Analysis) -> int:
    """Designs without a usable record (missing or corrupt)."""
    return int((~analysis.results["status"].isin(USABLE)).sum())


def check_report_dir(run_dir: Path) -> None:
    """Raise StudyError unless ``run_dir`` holds a study (``config.toml``) and at least one record.

    Checked before anything is written, so a refused ``report DIR`` leaves the directory as it was.
    """
    if not (run_dir / CONFIG_NAME).is_file():
        raise StudyError(f"{run_dir}: not a study directory (no {CONFIG_NAME})")
    if not RunStore(run_dir, create=False).keys():
        raise StudyError(f"{run_dir}: no run records in {run_dir / 'records'}; run the sweep first")


def run_study(study: Study, opts: SweepOptions, stream: TextIO | None = None) -> dict[str, Any]:
    """Run the missing design runs and figure runs of ``study`` into ``opts.out``; returns the summary."""
    t0 = time.perf_counter()
    run_dir = opts.out
    run_dir.mkdir(parents=True, exist_ok=True)
    write_config(study, run_dir)
    designs = expand(study)
    store = RunStore(run_dir)
    dims = tuple(sorted({d["labels"]["dim"] for d in designs}))
    held = expand_holdout(study)  # before an adaptive design adds points: its held-out set stays fixed
    adaptive = None
    with study_executor(opts.kind, opts.workers, opts.scheduler, study.scene, dims) as executor:
        if study.adaptive is not None:
            def run_round(round_designs: list[dict]) -> dict[str, int]:
                return run_designs(round_designs, store, run_record, executor, solver_version=SOLVER_VERSION,
                                   progress=opts.progress, progress_stream=stream)
            adaptive = drive_adaptive(study, store, run_round)
            study, designs, counts = adaptive.study, expand(adaptive.study), dict(adaptive.counts or {})
        else:
            counts = run_designs(designs, store, run_record, executor, solver_version=SOLVER_VERSION,
                                 progress=opts.progress, progress_stream=stream)
        held_counts = run_designs(held, store, run_record, executor, solver_version=SOLVER_VERSION,
                                  progress=opts.progress, progress_stream=stream) if held else {}
        analysis, outputs = _analyse(study, designs, store, run_dir, held)
        if adaptive is not None:
            outputs = {**outputs, "adaptive": adaptive.to_dict()}
        plan = _figure_plan(study, run_dir, analysis)
        fig_executor = executor if opts.kind in LOCAL_KINDS else SerialExecutor()
        figure_counts = run_figure_runs(plan, fig_executor)
    counts = {**counts, "runs_missing": _missing(analysis),
              "holdout_runs": {k: held_counts.get(k, 0) for k in ("runs_total", "runs_computed", "runs_reused",
                                                                   "runs_diverged", "runs_lost")}}
    return _finish(run_dir, counts, figure_counts, plan, analysis, outputs, t0, "sweep")


def report_study(run_dir: Path, study: Study | None = None) -> dict[str, Any]:
    """Re-analyse and re-render a study directory from its records (optionally with another `study`
    object for the same designs, e.g. changed filter thresholds); simulates nothing. StudyError if
    ``run_dir`` has no config or no records (``check_report_dir``), before anything is written."""
    t0 = time.perf_counter()
    check_report_dir(run_dir)
    study = study if study is not None else load_study(run_dir / CONFIG_NAME)
    store = RunStore(run_dir, create=False)
    held, adaptive = None, None
    if study.adaptive is not None:  # replay the design the sweep ran (its config.toml), then analyse `study`
        held = expand_holdout(study)
        adaptive = drive_adaptive(load_study(run_dir / CONFIG_NAME), store)
        study = dataclasses.replace(study, points=adaptive.study.points, design_size=len(adaptive.study.points))
    designs = expand(study)
    analysis, outputs = _analyse(study, designs, store, run_dir, held)
    if adaptive is not None:
        outputs = {**outputs, "adaptive": adaptive.to_dict()}
    df = analysis.results
    ran = df["status"].isin(USABLE)
    counts = {"runs_total": len(df), "runs_reused": int(ran.sum()), "runs_computed": 0,
              "runs_missing": int((~ran).sum()), "runs_diverged": int((df["status"] == "diverged").sum()),
              "runs_failed": int((df["status"] == "failed").sum())}
    plan = _figure_plan(study, run_dir, analysis)
    done = sum(r.done for r in plan)
    figure_counts = {"total": len(plan), "computed": 0, "reused": done, "missing": len(plan) - done}
    return _finish(run_dir, counts, figure_counts, plan, analysis, outputs, t0, "report")
