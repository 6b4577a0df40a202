"""Command line of the study driver.

    python -m mps_opt.sweep [--study NAME|PATH] [--out DIR] [--workers N]
                            [--executor process|dask-local|dask|serial] [--scheduler ADDRESS]
                            [--set section.key=value ...] [--progress auto|bar|lines|off]
    python -m mps_opt.sweep report DIR [--wait]
    python -m mps_opt.sweep predict DIR NAME=VALUE ... [--policy clip|mask] [--json]

Bad input (unknown study, bad --set key or value, workers < 1, an --out that is a file or not
writable, a report DIR without records, ...) exits with status 2 and one line on stderr, before any
compute. A run directory is used by one process at a time (flock on ``DIR/.lock``): a second sweep
or report of it exits 2 naming the holder's pid, or with ``--wait`` waits for it.

Exit status: 0 done; 1 done but PARTIAL (some runs have no record: summary.json says
``"partial": true``; rerunning the command computes them); 2 refused input; 130 Ctrl-C, 143 SIGTERM
(workers are stopped, finished runs kept).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mps_opt.config import ConfigError
from mps_opt.config import parse_set as _config_parse_set
from mps_opt.runs.executors import EXECUTORS
from mps_opt.runs.store import DirBusyError, DirLock
from mps_opt.study.definition import StudyError, available_studies, load_study

__all__ = ["main", "parse_set", "UsageError", "Terminated"]

DEFAULT_STUDY = "paper"
PROGRESS = {"auto": True, "bar": "bar", "lines": "lines", "off": False}


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit status 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the sweep stops as on Ctrl-C (workers terminated)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors raise UsageError instead of printing usage and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see --help)")


def _sweep_parser() -> _Parser:
    p = _Parser(prog="python -m mps_opt.sweep",
                description="Run a study (1-4 run-config inputs x dh), fit response surfaces, write the report. "
                            "`python -m mps_opt.sweep report DIR` re-renders a finished study; "
                            "`python -m mps_opt.sweep predict DIR beta=0.5 gamma=0.3` evaluates its surfaces.")
    p.add_argument("--study", default=DEFAULT_STUDY,
                   help=f"shipped study name ({', '.join(available_studies())}) or path to a .toml "
                        f"(default {DEFAULT_STUDY})")
    p.add_argument("--out", help="run directory (default ./sweep-<study name>)")
    p.add_argument("--workers", type=int, help="parallel runs (default: study's [executor], else os.cpu_count())")
    p.add_argument("--executor", choices=sorted(EXECUTORS), help="executor kind (default: study's [executor])")
    p.add_argument("--scheduler", help="dask scheduler address or scheduler-file (--executor dask)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="run-config override for every run, e.g. run.end_time=0.5 (repeatable)")
    p.add_argument("--filter", action="append", default=[], metavar="OBJECTIVE=THRESHOLD",
                   help='override a filter threshold, e.g. --filter "gradient_error_pct=< 0.2" (repeatable)')
    p.add_argument("--progress", choices=sorted(PROGRESS), default="auto",
                   help="progress display (auto: bar on a terminal, lines otherwise)")
    p.add_argument("--wait", action="store_true",
                   help="if another sweep or report uses --out, wait for it instead of refusing")
    return p


def _report_parser() -> _Parser:
    p = _Parser(prog="python -m mps_opt.sweep report",
                description="Re-analyse and re-render a study directory from its records (no simulation).")
    p.add_argument("dir", help="run directory written by python -m mps_opt.sweep")
    p.add_argument("--filter", action="append", default=[], metavar="OBJECTIVE=THRESHOLD",
                   help='re-filter with another threshold, e.g. --filter "compression_ratio=> 0.95"')
    p.add_argument("--wait", action="store_true",
                   help="if a sweep or report uses DIR, wait for it instead of refusing")
    return p


def _predict_parser() -> _Parser:
    p = _Parser(prog="python -m mps_opt.sweep predict",
                description="Mean +- std of every objective and P(feasible) per resolution at one point, from the "
                            "study's saved surfaces (surrogates.pkl); no simulation.")
    p.add_argument("dir", help="run directory written by python -m mps_opt.sweep")
    p.add_argument("point", nargs="*", metavar="NAME=VALUE",
                   help="every input of the study, by name or run-config key, e.g. beta=0.5 gamma=0.3")
    p.add_argument("--policy", choices=("clip", "mask"), help="diverged-run policy (default: the study's primary)")
    p.add_argument("--json", action="store_true", help="print the prediction as JSON")
    return p


def apply_filter(study, items: list[str]):
    """The study with `objective=THRESHOLD` filter overrides (validated like the study file's [filter])."""
    import dataclasses
    from types import MappingProxyType

    from mps_opt.study.definition import parse_filter

    if not items:
        return study
    merged = dict(study.filter)
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise UsageError(f"--filter {item!r}: expected objective=THRESHOLD, e.g. \"max_velocity=< 0.5\"")
        merged[key.strip()] = value.strip()
    try:
        parsed = parse_filter(merged, study.surrogate.objectives)
    except StudyError as exc:
        raise UsageError(f"--filter: {exc}") from None
    return dataclasses.replace(study, filter=MappingProxyType(dict(parsed)))


def parse_set(items: list[str]) -> dict[str, Any]:
    """``section.key=value`` strings to overrides (mps_opt.config.parse_set); UsageError on a malformed item."""
    try:
        return _config_parse_set(items)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def _check_writable(path: Path, what: str) -> None:
    """UsageError unless a file can be created in the directory ``path``.

    Probed by creating (and at once dropping) a temporary file: ``os.access`` says yes to root and
    on read-only mounts.
    """
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise UsageError(f"{what} {path}: not writable ({exc.strerror or exc})") from None


def _prepare_out(out: Path) -> None:
    """Create the run directory ``out`` if needed and check it is a writable directory."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the directory ({exc.strerror or exc})") from None
    _check_writable(out, "--out")
    if (out / "records").is_dir():
        _check_writable(out / "records", "--out")


def _lock(run_dir: Path, wait: bool) -> DirLock:
    """The held lock of ``run_dir``; UsageError if another process holds it (unless ``wait``)."""
    def waiting(pid: int | None) -> None:
        print(f"waiting: {run_dir} is in use by another sweep (pid {pid or '?'})", file=sys.stderr,
              flush=True)

    try:
        return DirLock(run_dir).acquire(wait=wait, on_wait=waiting)
    except DirBusyError as exc:
        raise UsageError(f"{run_dir} is in use by another sweep (pid {exc.pid or '?'}); wait for it "
                         "or pass --wait") from None
    except OSError as exc:
        raise UsageError(f"{run_dir}: cannot lock {run_dir / '.lock'} ({exc.strerror or exc})") from None


def _sweep(argv: list[str]) -> int:
    from mps_opt.sweep.pipeline import SweepOptions, run_study
    from mps_opt.study.definition import expand

    args = _sweep_parser().parse_args(argv)
    from mps_opt.study.robust import is_robust
    from mps_opt.sweep.campaign import is_campaign

    if is_robust(args.study):
        return _robust(args)
    if is_campaign(args.study):
        return _campaign(args)
    try:
        study = load_study(args.study)
        if args.set:
            study = study.with_overrides(parse_set(args.set))
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    study = apply_filter(study, args.filter)
    kind, workers = _executor_choice(args, study.executor)
    scheduler = args.scheduler or study.executor.scheduler
    if kind == "dask" and not scheduler:
        raise UsageError("--executor dask joins a running cluster: give --scheduler tcp://HOST:8786 "
                         "(or use --executor dask-local)")
    out = Path(args.out) if args.out else Path.cwd() / f"sweep-{study.name}"
    n_runs = len(expand(study))
    _prepare_out(out)
    with _lock(out, args.wait):
        print(f"mps_opt.sweep: study {study.name!r}, {n_runs} runs, executor {kind} x {workers} -> "
              f"{out.resolve()}", flush=True)
        try:
            summary = run_study(study, SweepOptions(out=out, kind=kind, workers=workers,
                                                    scheduler=scheduler, progress=PROGRESS[args.progress]))
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    return _print_result(summary, out)


def _executor_choice(args, executor) -> tuple[str, int]:
    """(kind, workers) from the command line, else the study file's [executor], else every core."""
    kind = args.executor or executor.kind
    workers = args.workers if args.workers is not None else (executor.workers or os.cpu_count() or 1)
    if workers < 1:
        raise UsageError(f"--workers {workers}: must be >= 1")
    return kind, workers


def _campaign(args) -> int:
    """A case study (kind = "cases"): methods x axes per scene group, then its registered report."""
    from mps_opt.sweep.campaign import expand_campaign, load_campaign, run_campaign

    if args.filter:
        raise UsageError("--filter applies to response-surface studies, not to case studies")
    try:
        camp = load_campaign(args.study)
        if args.set:  # fixed overrides of every group, validated like the file's own
            from mps_opt.sweep.campaign import parse_campaign

            extra = parse_set(args.set)
            raw = dict(camp.raw)
            raw["groups"] = [{**g, "set": {**(g.get("set") or {}), **extra}} for g in raw.get("groups", [])]
            camp = parse_campaign(raw, camp.source)
        n_runs = len(expand_campaign(camp))
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    kind, workers = _executor_choice(args, camp.executor)
    out = Path(args.out) if args.out else Path.cwd() / f"sweep-{camp.name}"
    _prepare_out(out)
    with _lock(out, args.wait):
        print(f"mps_opt.sweep: case study {camp.name!r}, {n_runs} runs, executor {kind} x {workers} -> "
              f"{out.resolve()}", flush=True)
        summary = run_campaign(camp, out, kind, workers, args.scheduler or camp.executor.scheduler,
                               progress=PROGRESS[args.progress])
    return _print_campaign(summary, out)


def _robust(args) -> int:
    """A robust calibration (kind = "robust"): every member study into OUT/<label>, then their combination."""
    from mps_opt.study.robust import load_robust
    from mps_opt.sweep.robust_run import run_robust

    if args.set or args.filter:
        raise UsageError("--set / --filter: a robust study's members are studies of their own; give each member's "
                         "overrides in its study file, or its thresholds as members.filter")
    try:
        r = load_robust(args.study)
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    ex = r.members[0].study.executor
    kind, workers = _executor_choice(args, ex)
    out = Path(args.out) if args.out else Path.cwd() / f"sweep-{r.name}"
    _prepare_out(out)
    with _lock(out, args.wait):
        print(f"mps_opt.sweep: robust study {r.name!r}, members {', '.join(m.label for m in r.members)}, "
              f"executor {kind} x {workers} -> {out.resolve()}", flush=True)
        try:
            summary = run_robust(r, out, kind, workers, args.scheduler or ex.scheduler, progress=PROGRESS[args.progress])
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    return _print_robust(summary, out)


def _print_robust(summary: dict[str, Any], out: Path) -> int:
    o = summary["optimum"]
    where = ", ".join(f"{n} = {o[n]:.4g}" for n in summary["inputs"])
    verdict = "feasible for every member" if o.get("feasible") else "no point feasible for every member; best"
    print(f"mps_opt.sweep: robust optimum {where} ({verdict}); binding: {', '.join(summary['binding']) or 'none'}; "
          f"{summary['runs']} runs, {summary['run_s'] / 60:.1f} min of run time; report "
          f"{out / 'report' / 'index.md'}", flush=True)
    return 0


def cost_text(summary: dict[str, Any]) -> str:
    """This invocation's wall time, and the runs' compute summed over the directory (resumes included)."""
    now = f"{summary['wall_s']:.1f} s now"
    compute = summary.get("compute") or {}
    if not compute.get("runs"):
        return now
    spent = compute["run_s"]
    spent = f"{spent:.0f} s" if spent < 120 else f"{spent / 60:.1f} min"
    return f"{now}, {spent} of run time over its {compute['runs']} runs"


def _print_campaign(summary: dict[str, Any], out: Path) -> int:
    """One-line result of a case study; returns the exit status (1 if runs are still missing)."""
    missing = int(summary.get("runs_missing") or 0)
    partial = f"PARTIAL: {missing} of {summary['runs_total']} runs missing; " if missing else ""
    where = (out / summary.get("results_file", "results.parquet")).parent
    print(f"mps_opt.sweep: {partial}{summary['runs_total']} runs ({summary.get('runs_computed', 0)} computed); "
          f"{cost_text(summary)}; report {where / 'report' / 'index.md'}", flush=True)
    return 1 if missing else 0


def _report(argv: list[str]) -> int:
    from mps_opt.sweep.pipeline import CONFIG_NAME, check_report_dir, report_study

    args = _report_parser().parse_args(argv)
    run_dir = Path(args.dir)
    from mps_opt.study.robust import is_robust

    if is_robust(run_dir / CONFIG_NAME):
        from mps_opt.sweep.robust_run import report_robust

        if args.filter:
            raise UsageError("--filter: a robust study's thresholds are its members'; give them as members.filter")
        _check_writable(run_dir, "report")
        with _lock(run_dir, args.wait):
            try:
                return _print_robust(report_robust(run_dir), run_dir)
            except StudyError as exc:
                raise UsageError(str(exc)) from None
    try:
        check_report_dir(run_dir)  # before anything is created there (the lock file included)
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    _check_writable(run_dir, "report")
    if (run_dir / "report").is_dir():
        _check_writable(run_dir / "report", "report")
    from mps_opt.sweep.campaign import is_campaign, report_campaign

    with _lock(run_dir, args.wait):
        if is_campaign(run_dir / CONFIG_NAME):
            return _print_campaign(report_campaign(run_dir), run_dir)
        try:
            study = apply_filter(load_study(run_dir / CONFIG_NAME), args.filter)
        except StudyError as exc:
            raise UsageError(f"{run_dir / CONFIG_NAME}: {exc}") from None
        try:
            summary = report_study(run_dir, study=study)
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    return _print_result(summary, run_dir)


def _predict(argv: list[str]) -> int:
    import json

    from mps_opt.analysis.predict import format_prediction, predict

    args = _predict_parser().parse_args(argv)
    point: dict[str, str] = {}
    for item in args.point:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise UsageError(f"predict {item!r}: expected NAME=VALUE, e.g. beta=0.5")
        point[name.strip()] = value.strip()
    try:
        result = predict(Path(args.dir), policy=args.policy, **point)
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    print(json.dumps(result, indent=1) if args.json else format_prediction(result), flush=True)
    return 0


def _point_text(summary: dict[str, Any], o: dict[str, Any]) -> str:
    """'beta=0.910 gamma=0.370' for the study's inputs (names and precision from the summary)."""
    from mps_opt.study.axes import format_value

    inputs = summary.get("inputs") or [{"name": n, "log": False, "domain": [0.0, 1.0]} for n in ("beta", "gamma")]
    return " ".join(f"{i['name']}={format_value(o[i['name']], i['log'], tuple(i['domain']))}" for i in inputs)


def _print_result(summary: dict[str, Any], out: Path) -> int:
    """Print the one-line result; returns the exit status (1 if the study is partial)."""
    o = summary.get("optimum")
    runs = (f"{summary['runs_total']} runs ({summary['runs_computed']} computed, {summary['runs_reused']} "
            f"reused, {summary['runs_diverged']} diverged)")
    if o is None:
        best = "no surfaces fitted"
    elif o["feasible"]:
        best = f"optimum {_point_text(summary, o)} (feasible, P={o['p_feasible']:.2f})"
    else:
        best = f"NO feasible point; best P(feasible)={o['p_feasible']:.2g} at {_point_text(summary, o)}"
    partial = ""
    if summary.get("partial"):
        partial = (f"PARTIAL: {summary['runs_missing']} of {summary['runs_total']} runs missing (rerun the "
                   f"sweep to compute them; this analysis is in {summary.get('results_file')}); ")
    held = (summary.get("holdout") or {}).get("pooled") or {}
    if held.get("n"):
        best += f"; held-out coverage {held['coverage']:.0%} of {held['n']}"
    print(f"mps_opt.sweep: {partial}{runs}; {best}; {cost_text(summary)}; report "
          f"{out / 'report' / 'index.md'}", flush=True)
    return 1 if summary.get("partial") else 0


COMMANDS = {"report": _report, "predict": _predict}
"""Subcommands by first argument; anything else is a sweep."""


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """While active (main thread only), SIGTERM raises Terminated, so the executors' interrupt path
    stops the workers and the store keeps the finished runs; a second SIGTERM during that cleanup
    is ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    # dask.distributed logs every worker start/stop at INFO; keep its warnings only (also in the
    # nanny subprocesses, which inherit the environment); an explicit user setting wins
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    command = COMMANDS.get(argv[0], _sweep) if argv else _sweep
    try:
        with _sigterm_interrupts():
            return command(argv[1:] if command is not _sweep else argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("interrupted: finished runs are kept in the store; rerun the same command to resume",
              file=sys.stderr)
        return 128 + signal.SIGTERM if isinstance(exc, Terminated) else 130
