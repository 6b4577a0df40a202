"""What a study directory cost to compute: the runs' own times summed over every record it holds (design,
held-out and figure re-runs, reused ones included), so a resumed or re-rendered study still states the
cost of producing it, beside the wall time of the invocation that wrote the report."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from mps_opt.runs.store import RunStore

__all__ = ["compute_cost", "directory_compute_cost"]


def _seconds(value: Any) -> float:
    """A finite non-negative float, else 0 (a record from an older schema may lack a timing)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return 0.0
    return x if x == x and 0.0 <= x < float("inf") else 0.0


def compute_cost(records: Iterable[Mapping[str, Any]]) -> dict[str, float | int]:
    """Sum of the records' ``timings``: ``runs``, ``run_s`` (each run's wall time, compile included, s)
    and ``cpu_s`` (the time loops' CPU time, every thread; a record from before that field counts its
    loop's wall time ``run_s`` instead)."""
    runs, run_s, cpu_s = 0, 0.0, 0.0
    for rec in records:
        timings = rec.get("timings") or {}
        runs += 1
        run_s += _seconds(timings.get("wall_s"))
        cpu = timings.get("cpu_time_s")
        cpu_s += _seconds(cpu) if cpu is not None else _seconds(timings.get("run_s"))
    return {"runs": runs, "run_s": run_s, "cpu_s": cpu_s}


def _readable(paths: Iterable[Path]) -> Iterable[Mapping[str, Any]]:
    for path in paths:
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue  # a damaged record is the store's business (it quarantines it); it costs nothing here
        if isinstance(rec, Mapping):
            yield rec


def directory_compute_cost(store: RunStore, extra_records: Iterable[Path] = (),
                           solver_version: str | None = None) -> dict[str, float | int]:
    """``compute_cost`` of every record in ``store`` plus the record files ``extra_records`` (figure
    re-runs keep theirs in their own run directories); with ``solver_version``, only records of that
    solver (records of an older kernel left in the directory are not part of this study's cost)."""
    paths = [store.path(k) for k in store.keys()]
    recs = _readable([*paths, *(p for p in extra_records if p.is_file())])
    if solver_version is not None:
        recs = (r for r in recs if r.get("solver_version") == solver_version)
    return compute_cost(recs)
