"""Sweep loop: run the design runs whose records are missing, write each record as it finishes.

``run_designs`` keys every design, reuses the valid records in the store, submits the rest to an
executor and writes each record the moment its future completes, so killing the sweep loses only
the runs in flight. Exceptions of ``run_fn`` become ``status="failed"`` records, and so does a run
whose worker process died under it on every attempt (``WorkerDiedError`` of the process pool, which
restarts itself and resubmits such runs a few times first). Other executor-level failures (pickling
errors, a dask run whose workers kept dying, an executor refusing work) are logged, not stored, and
retried next time.
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import socket
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from datetime import datetime, timezone
from typing import Any, TextIO, Union

from mps_opt.runs.executors import WorkerDiedError
from mps_opt.runs.store import STATUSES, RunStore, canonical_json, run_key

__all__ = ["run_designs", "execute_run", "STATUSES"]

log = logging.getLogger(__name__)

RunFn = Callable[[dict], dict]
Progress = Union[bool, str]


# --------------------------------------------------------------------------- worker side


def _failed(reason: str, **extra: Any) -> dict[str, Any]:
    return {"status": "failed", "reason": reason, "metrics": {}, "timings": {}, **extra}


def execute_run(run_fn: RunFn, run_config: dict) -> dict[str, Any]:
    """Call ``run_fn(run_config)`` in the worker and always return a storable record.

    An exception (or ``sys.exit``), a non-dict result, an unknown ``status`` or a non-JSON-serialisable record turn
    into a ``failed`` record (reason = exception text, plus ``traceback``). Adds ``sweep.wall_s``,
    ``sweep.host`` and ``sweep.pid`` for provenance.
    """
    t0 = time.perf_counter()
    try:
        record = run_fn(run_config)
    except (Exception, SystemExit) as exc:  # KeyboardInterrupt still stops the sweep
        record = _failed(f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    else:
        if not isinstance(record, dict):
            record = _failed(f"run_fn returned {type(record).__name__}, not a dict")
        elif record.get("status") not in STATUSES:
            record = _failed(f"run_fn returned status {record.get('status')!r}; "
                             f"expected one of {STATUSES}")
        else:
            try:
                json.dumps(record, allow_nan=True)
            except (TypeError, ValueError) as exc:
                record = _failed(f"record not JSON-serialisable: {exc}")
    sweep = dict(record.get("sweep") or {})
    sweep.update(wall_s=time.perf_counter() - t0, host=socket.gethostname(), pid=os.getpid())
    return {**record, "sweep": sweep}


# --------------------------------------------------------------------------- progress


def _fmt_duration(seconds: float | None) -> str:
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


def _progress_mode(progress: Progress, stream: TextIO) -> str:
    """'off', 'bar' (tqdm) or 'lines' (one plain line per run: logs, CI, redirected output)."""
    if progress is False or progress is None:
        return "off"
    if isinstance(progress, str):
        if progress not in ("bar", "lines"):
            raise ValueError(f"progress must be a bool, 'bar' or 'lines', got {progress!r}")
        return progress
    if os.environ.get("CI", "").strip().lower() in ("true", "1", "yes"):
        return "lines"
    isatty = getattr(stream, "isatty", None)
    return "bar" if callable(isatty) and isatty() else "lines"


class _Progress:
    """Counts ok/diverged/failed(/lost) and reports them as a tqdm bar or plain lines."""

    def __init__(self, mode: str, total: int, counts: Counter, stream: TextIO) -> None:
        self.mode, self.total, self.counts, self.stream = mode, total, counts, stream
        self.done = sum(counts.values())
        self.start_done = self.done
        self.t0 = time.monotonic()
        self.bar = None
        if mode == "bar":
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=self.done, file=stream, unit="run",
                            dynamic_ncols=True, smoothing=0.1)
            self.bar.set_postfix(self._postfix(), refresh=True)

    def _postfix(self) -> dict[str, int]:
        post = {s: self.counts[s] for s in STATUSES}
        if self.counts["lost"]:
            post["lost"] = self.counts["lost"]
        return post

    def eta(self) -> float | None:
        computed = self.done - self.start_done
        if computed <= 0:
            return None
        return (time.monotonic() - self.t0) / computed * (self.total - self.done)

    def update(self, status: str, key: str, name: str = "", reason: str = "", seconds: float | None = None) -> None:
        self.counts[status] += 1
        self.done += 1
        if self.bar is not None:
            self.bar.set_postfix(self._postfix(), refresh=False)
            self.bar.update(1)
        elif self.mode == "lines":
            counts = " ".join(f"{k}={v}" for k, v in self._postfix().items())
            self.stream.write(f"[{self.done}/{self.total}] {counts} eta {_fmt_duration(self.eta())}"
                              f" | {name + ' ' if name else ''}{status}{': ' + reason[:80] if reason else ''}"
                              f"{f' in {seconds:.1f} s' if seconds is not None else ''} ({key})\n")
            self.stream.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_name(labels) -> str:
    """A run named by its design labels, e.g. 'kk_report dh=0.015 seed=3' (group, scene, dim left out)."""
    if not labels:
        return ""
    parts = []
    for k, v in labels.items():
        if k in ("group", "scene", "dim") or v is None:
            continue
        parts.append(str(v) if k == "method" else f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")
    return " ".join(parts)


# --------------------------------------------------------------------------- driver


def _check_picklable(run_fn: RunFn) -> None:
    try:
        pickle.dumps(run_fn)
    except Exception as exc:
        raise TypeError(
            f"run_fn {run_fn!r} cannot be pickled ({exc}); pass a module-level function by "
            "reference (no lambda, closure or bound method of an unpicklable object)"
        ) from exc


def _plain(obj: Any) -> Any:
    """The plain-JSON form that was hashed (lists for tuples, Python numbers for numpy)."""
    return json.loads(canonical_json(obj))


def _unique_keys(designs: Sequence[Mapping[str, Any]], solver_version: str) -> dict[str, dict]:
    """key -> design as plain JSON, in design order; duplicated run_configs share one run."""
    by_key: dict[str, dict] = {}
    for design in designs:
        key = run_key(design["run_config"], solver_version)
        if key not in by_key:
            by_key[key] = {"run_config": _plain(design["run_config"]),
                           "labels": _plain(dict(design.get("labels") or {}))}
    if len(by_key) != len(designs):
        log.warning("%d design(s) repeat the run_config of an earlier design; each distinct "
                    "config is run once", len(designs) - len(by_key))
    return by_key


def run_designs(
    designs: Sequence[Mapping[str, Any]],
    store: RunStore,
    run_fn: RunFn,
    executor: Executor,
    *,
    solver_version: str,
    progress: Progress = True,
    retry_failed: bool = False,
    max_in_flight: int | None = None,
    progress_stream: TextIO | None = None,
) -> dict[str, int]:
    """Run every design whose record is missing from ``store``; returns counts of the sweep.

    Each design is ``{"run_config": {...}, "labels": {...}}``; ``run_fn(run_config)`` runs in the
    executor's workers and must be a picklable module-level function. Temp files of a killed sweep
    are removed and corrupt records moved aside (and recomputed) first. ``retry_failed=True`` also
    recomputes stored ``failed`` records. ``max_in_flight`` bounds the submitted-but-unfinished
    runs (default: the executor's ``max_in_flight`` attribute if any, else all at once).
    ``progress``: True picks a tqdm bar on a TTY and plain lines otherwise or when ``CI=true``;
    ``"bar"``/``"lines"`` force one, False is silent. Output goes to ``progress_stream``
    (default ``sys.stdout``).

    Returns ``runs_total`` (distinct configs), ``runs_reused``, ``runs_computed`` (records written
    now), ``runs_diverged`` and ``runs_failed`` (over the whole study: reused + computed),
    ``corrupt_recomputed`` (corrupt records found, hence recomputed) and ``runs_lost`` (executor
    failures: no record written, retried by the next call). ``runs_total == runs_reused +
    runs_computed + runs_lost``. If the executor refuses a submission (raises from ``submit``),
    nothing more is submitted: the runs in flight are awaited and the unsubmitted ones counted
    lost, so the caller gets counts (and a partial study) instead of an exception.
    """
    _check_picklable(run_fn)
    stream = progress_stream if progress_stream is not None else sys.stdout
    mode = _progress_mode(progress, stream)
    by_key = _unique_keys(designs, solver_version)

    store.cleanup_temp()
    present, corrupt = store.scan(by_key)
    if corrupt:
        log.warning("%d corrupt record(s) moved to %s and recomputed: %s", len(corrupt),
                    store.corrupt_dir, "; ".join(f"{k}: {why}" for k, why in corrupt))
    counts: Counter = Counter()
    reused: set[str] = set()
    for key in present:
        status = store.read(key)["status"]
        if retry_failed and status == "failed":
            continue
        reused.add(key)
        counts[status] += 1
    todo = [k for k in by_key if k not in reused]
    log.info("sweep %s: %d runs, %d reused, %d to compute", store.root, len(by_key), len(reused),
             len(todo))

    window = max_in_flight or getattr(executor, "max_in_flight", None) or max(len(todo), 1)
    reporter = _Progress(mode, len(by_key), counts, stream)
    computed = 0
    pending = iter(todo)
    in_flight: dict[Future, str] = {}
    try:
        while True:
            for key in pending:
                try:
                    in_flight[executor.submit(execute_run, run_fn, by_key[key]["run_config"])] = key
                except Exception as exc:  # the executor refuses work: stop submitting
                    unsubmitted = [key, *pending]
                    log.error("executor refused run %s (%s: %s); %d run(s) not submitted, retried "
                              "next time", key, type(exc).__name__, exc, len(unsubmitted))
                    for lost in unsubmitted:
                        reporter.update("lost", lost)
                    break
                if len(in_flight) >= window:
                    break
            if not in_flight:
                break
            done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            for future in done:
                key = in_flight.pop(future)
                try:
                    record = future.result()
                except WorkerDiedError as exc:  # killed its worker on every attempt: a failure
                    log.error("run %s failed: %s", key, exc)
                    record = _failed(str(exc))
                except Exception as exc:  # task cancelled, pickling failed, dask gave up...
                    log.error("run %s lost (no record written, retried next time): %s: %s",
                              key, type(exc).__name__, exc)
                    reporter.update("lost", key, run_name(by_key[key].get("labels")))
                    continue
                design = by_key[key]
                record["sweep"] = {
                    **record.get("sweep", {}), "key": key, "solver_version": solver_version,
                    "labels": design["labels"], "run_config": design["run_config"],
                    "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                }
                store.write(key, record)
                computed += 1
                wall = (record.get("sweep") or {}).get("wall_s", (record.get("timings") or {}).get("wall_s"))
                reporter.update(record["status"], key, run_name(design["labels"]),
                                str(record.get("reason") or "") if record["status"] != "ok" else "",
                                float(wall) if isinstance(wall, (int, float)) else None)
    except BaseException:
        for future in in_flight:
            future.cancel()
        raise
    finally:
        reporter.close()

    return {
        "runs_total": len(by_key),
        "runs_reused": len(reused),
        "runs_computed": computed,
        "runs_diverged": counts["diverged"],
        "runs_failed": counts["failed"],
        "corrupt_recomputed": len(corrupt),
        "runs_lost": counts["lost"],
    }
