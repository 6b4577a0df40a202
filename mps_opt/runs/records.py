"""Run records: the content-addressed key of a run config and the checks a stored record must pass.

``run_key(run_config, solver_version)`` hashes the canonical JSON of the config with the kernel version, so
a changed config or kernel gets a new record; ``check_record`` refuses a record that does not belong to its key.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["canonical_json", "run_key", "check_record", "CorruptRecordError", "STATUSES", "KEY_LENGTH"]

KEY_LENGTH = 16
#: Status values a stored run record may carry.
STATUSES = ("ok", "diverged", "failed")


class CorruptRecordError(ValueError):
    """A record file exists but is not a usable record (truncated JSON, bad status, wrong run...)."""


def _canonical(obj: Any, path: str = "$") -> Any:
    """Return ``obj`` as plain JSON types, rejecting anything whose encoding would be ambiguous."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj)  # json encodes floats with float.__repr__: 0.1 != 0.1000000001
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                # json.dumps would silently turn 1 into "1" and make {1: x} collide with {"1": x}
                raise TypeError(f"run_config key {k!r} at {path} is not a str")
            out[k] = _canonical(v, f"{path}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_canonical(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    tolist = getattr(obj, "tolist", None)  # numpy scalars/arrays (np.int64 is not an int subclass)
    if callable(tolist):
        return _canonical(tolist(), path)
    raise TypeError(
        f"run_config value at {path} of type {type(obj).__name__} is not JSON-serialisable"
    )


def canonical_json(obj: Any) -> str:
    """Canonical JSON text of ``obj``: sorted keys, no whitespace, floats by ``repr``.

    ints and floats stay distinct (``1`` and ``1.0`` give different text), tuples encode as lists,
    numpy scalars as their Python value.
    """
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def run_key(run_config: Mapping[str, Any], solver_version: str) -> str:
    """Content address of one run: first 16 hex chars of sha256(canonical JSON of config + version).

    Stable across processes and machines (no use of ``hash()``); any change of a config value or of
    ``solver_version`` gives a new key, so results of an older solver are never reused silently.
    """
    if not isinstance(solver_version, str) or not solver_version:
        raise ValueError("solver_version must be a non-empty str")
    text = canonical_json({"run_config": run_config, "solver_version": solver_version})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:KEY_LENGTH]


def check_record(record: Any, key: str) -> None:
    """Raise CorruptRecordError unless ``record`` is a usable record of the run ``key``.

    Checked: a JSON object whose ``status`` is one of ``STATUSES``; ``metrics``, when present, a dict
    (a non-empty one for ``ok``: an ``ok`` run without metrics is useless to the analysis); and,
    where the record carries the driver's ``sweep`` block, its ``sweep.key`` equals ``key`` and its
    ``sweep.run_config`` hashed with ``sweep.solver_version`` gives ``key`` (a record copied from
    another design point, or edited, fails here). Records without a ``sweep`` block (hand-written
    ones) are checked for status and metrics only.
    """
    if not isinstance(record, dict):
        raise CorruptRecordError(f"top level is {type(record).__name__}, not an object")
    status = record.get("status")
    if not isinstance(status, str):
        raise CorruptRecordError("no 'status' field")
    if status not in STATUSES:
        raise CorruptRecordError(f"status {status!r} is not one of {', '.join(STATUSES)}")
    metrics = record.get("metrics")
    if metrics is not None and not isinstance(metrics, dict):
        raise CorruptRecordError(f"'metrics' is {type(metrics).__name__}, not an object")
    if status == "ok" and not metrics:
        raise CorruptRecordError("status 'ok' but no metrics")
    sweep = record.get("sweep")
    if sweep is None:
        return
    if not isinstance(sweep, dict):
        raise CorruptRecordError(f"'sweep' is {type(sweep).__name__}, not an object")
    if "key" in sweep and sweep["key"] != key:
        raise CorruptRecordError(f"record of run {sweep['key']!r} stored under key {key!r}")
    if "run_config" in sweep:
        version = sweep.get("solver_version")
        try:
            actual = run_key(sweep["run_config"], version)
        except (TypeError, ValueError) as exc:
            raise CorruptRecordError(f"sweep.run_config / solver_version unusable: {exc}") from None
        if actual != key:
            raise CorruptRecordError(f"sweep.run_config (solver {version!r}) hashes to {actual}, "
                                     f"not to the file's key {key}")
