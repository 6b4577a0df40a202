"""Resumable, content-addressed store of sweep run records (one JSON file per design run).

A run is identified by ``run_key(run_config, solver_version)``; its record lives in
``<root>/records/<key>.json``. Every write is atomic (hidden temp file, fsync, ``os.replace``), so
a killed sweep leaves either a complete record or none, and a rerun computes only what is missing.

Layout::

    <root>/records/<key>.json              one record per finished run
    <root>/records/.<key>.json.tmp-*       in-flight temp files (hidden, never end in .json)
    <root>/records/corrupt/<key>.json.bad  unreadable or inconsistent records moved aside by ``scan``
    <root>/results.parquet                 table written by ``write_parquet``
    <root>/.lock                           held (flock) by the process using the directory

Records are written with Python's ``json`` (``allow_nan=True``), so non-finite metrics of diverged
runs survive as ``NaN`` / ``Infinity`` tokens instead of being clipped or dropped. Record and parquet
files get the umask's default mode (like every other file the sweep writes), not mkstemp's 0600.

A record is trusted only if it is consistent with its file name (see ``check_record``): a record that
parses but is damaged, carries an unknown status, or belongs to another run config is treated like a
truncated one (moved aside and recomputed).
"""

from __future__ import annotations

import json
import logging
import os
import re
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

if TYPE_CHECKING:  # pandas is imported lazily: worker processes import this module too
    import pandas as pd

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["canonical_json", "run_key", "RunStore", "CorruptRecordError", "GATHER_ONLY_STATUSES",
           "STATUSES", "check_record", "DirLock", "DirBusyError", "LOCK_NAME"]

from mps_opt.runs.dir_lock import LOCK_NAME, DirBusyError, DirLock
from mps_opt.runs.records import STATUSES, CorruptRecordError, canonical_json, check_record, run_key

log = logging.getLogger(__name__)

_KEY_RE = re.compile(r"[A-Za-z0-9_-]+")
_TEMP_MARK = ".tmp-"
#: Status values that ``gather`` puts in rows without a usable record (never written to records).
GATHER_ONLY_STATUSES = ("missing", "corrupt")
#: Fixed leading columns of ``gather`` (after the design labels).
_BASE_COLUMNS = ("key", "status", "reason")
_TIMING_PREFIX = "timings."


# --------------------------------------------------------------------------- file helpers


def _fsync_dir(path: Path) -> None:
    """fsync a directory so a rename inside it survives a power cut (no-op where unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    """The process umask, read without changing it where Linux reports it (``/proc/self/status``).

    The fallback (set and restore) briefly changes the umask of the whole process, so it is only
    used where ``/proc`` does not tell.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def _hidden_temp(directory: Path, final_name: str) -> tuple[int, Path]:
    """Create a hidden temp file next to ``final_name``; its name never ends in ``.json``.

    mkstemp creates it 0600; it is given the mode a plain ``open`` would (0666 minus the umask), so
    records and tables are as readable as the sweep's other files.
    """
    fd, name = tempfile.mkstemp(dir=directory, prefix=f".{final_name}{_TEMP_MARK}{os.getpid()}-")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
    except BaseException:
        os.close(fd)
        os.unlink(name)
        raise
    return fd, Path(name)


def _is_temp(name: str) -> bool:
    return name.startswith(".") and _TEMP_MARK in name


# --------------------------------------------------------------------------- store


class RunStore:
    """One JSON record per run under ``<root>/records``; atomic writes, corruption scan, gather.

    ``create=True`` makes ``records/`` (and ``root``) at once; with ``create=False`` nothing on disk
    is touched until the first ``write`` makes them, so only reading a directory (``report DIR``)
    leaves it as it was.

    Not safe for two sweeps writing the same root at once (``cleanup_temp`` would remove the other
    sweep's in-flight temp files): hold ``DirLock(root)`` while using it, as the CLI does.
    """

    def __init__(self, root: PathLike, *, create: bool = True) -> None:
        self.root = Path(root)
        self.records_dir = self.root / "records"
        self.corrupt_dir = self.records_dir / "corrupt"
        if create:
            self.records_dir.mkdir(parents=True, exist_ok=True)

    def __repr__(self) -> str:
        return f"RunStore({str(self.root)!r})"

    # ---- single records

    def path(self, key: str) -> Path:
        """Path of the record file of ``key`` (whether or not it exists)."""
        if not isinstance(key, str) or not _KEY_RE.fullmatch(key):
            raise ValueError(f"invalid run key {key!r}")
        return self.records_dir / f"{key}.json"

    def write(self, key: str, record: Mapping[str, Any]) -> Path:
        """Atomically write ``record`` as ``<key>.json`` (hidden temp file, fsync, replace)."""
        final = self.path(key)
        if "status" not in record:
            raise ValueError(f"record for {key} has no 'status'")
        data = json.dumps(record, indent=1, allow_nan=True).encode("utf-8") + b"\n"
        self.records_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = _hidden_temp(self.records_dir, final.name)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.records_dir)
        return final

    def _load(self, key: str) -> dict[str, Any] | None:
        """Parse the record of ``key``; None if absent, CorruptRecordError if unusable.

        Unusable: unreadable, not JSON, or failing ``check_record`` (wrong status, no metrics for
        ``ok``, a record of another run config).
        """
        p = self.path(key)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as exc:
            raise CorruptRecordError(f"unreadable: {exc}") from exc
        try:
            record = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CorruptRecordError(f"invalid JSON ({len(text)} bytes): {exc}") from exc
        check_record(record, key)
        return record

    def read(self, key: str) -> dict[str, Any] | None:
        """The record of ``key``, or None if it was never written. Raises CorruptRecordError."""
        return self._load(key)

    # ---- whole-store operations

    def scan(self, keys: Iterable[str]) -> tuple[set[str], list[tuple[str, str]]]:
        """Split ``keys`` into valid records and corrupt ones; corrupt files are moved aside.

        Corrupt means unreadable or failing ``check_record`` (see ``_load``). Returns ``(present, corrupt)``: ``present`` holds keys with a readable record, ``corrupt``
        ``(key, reason)`` pairs whose file was moved to ``records/corrupt/<key>.json.bad`` (an older
        ``.bad`` of the same key is overwritten), so the run counts as missing and is recomputed.
        """
        present: set[str] = set()
        corrupt: list[tuple[str, str]] = []
        for key in keys:
            try:
                record = self._load(key)
            except CorruptRecordError as exc:
                self._quarantine(key)
                corrupt.append((key, str(exc)))
                continue
            if record is not None:
                present.add(key)
        return present, corrupt

    def _quarantine(self, key: str) -> Path:
        self.corrupt_dir.mkdir(exist_ok=True)
        dest = self.corrupt_dir / f"{key}.json.bad"
        os.replace(self.path(key), dest)
        return dest

    def cleanup_temp(self) -> int:
        """Remove temp files left by a killed sweep (records and parquet); returns how many."""
        removed = 0
        for directory in (self.records_dir, self.root):
            if not directory.is_dir():
                continue
            for p in directory.iterdir():
                if p.is_file() and _is_temp(p.name):
                    p.unlink(missing_ok=True)
                    removed += 1
        if removed:
            log.info("removed %d leftover temp file(s) in %s", removed, self.root)
        return removed

    def keys(self) -> list[str]:
        """Keys of all record files currently in the store (sorted; validity not checked)."""
        if not self.records_dir.is_dir():
            return []
        return sorted(p.stem for p in self.records_dir.glob("*.json") if not _is_temp(p.name))

    # ---- tables

    def gather(
        self, designs: Sequence[Mapping[str, Any]], *, solver_version: str | None = None
    ) -> pd.DataFrame:
        """One row per design: its labels, ``key``, ``status``, ``reason``, metrics, timings.

        A design's key is ``design["key"]`` if given, else ``run_key(design["run_config"],
        solver_version)``. Columns: the label names (in first-seen order), ``key``, ``status``,
        ``reason``, each metric under its record name, each timing as ``timings.<name>``. Designs
        without a record get status ``"missing"``, unusable ones (see ``_load``) ``"corrupt"`` (the
        file is left in place: ``scan`` moves it); their metrics are NaN. Values are copied as stored (NaN/inf kept, nothing clipped or rounded).
        """
        import pandas as pd

        rows: list[dict[str, Any]] = []
        label_cols: dict[str, None] = {}
        metric_cols: dict[str, None] = {}
        timing_cols: dict[str, None] = {}
        for i, design in enumerate(designs):
            key = design.get("key")
            if key is None:
                if solver_version is None:
                    raise ValueError(f"design {i} has no 'key'; pass solver_version= to compute it")
                key = run_key(design["run_config"], solver_version)
            labels = dict(design.get("labels") or {})
            label_cols.update(dict.fromkeys(labels))
            try:
                record = self._load(key)
            except CorruptRecordError as exc:
                record = {"status": "corrupt", "reason": str(exc)}
            if record is None:
                record = {"status": "missing", "reason": "no record"}
            metrics = dict(record.get("metrics") or {})
            timings = {f"{_TIMING_PREFIX}{k}": v for k, v in (record.get("timings") or {}).items()}
            metric_cols.update(dict.fromkeys(metrics))
            timing_cols.update(dict.fromkeys(timings))
            rows.append(
                {**labels, "key": key, "status": record["status"], "reason": record.get("reason"),
                 **metrics, **timings}
            )
        clashes = (set(label_cols) & set(_BASE_COLUMNS)) | (
            set(metric_cols) & (set(label_cols) | set(_BASE_COLUMNS))
        )
        if clashes:
            raise ValueError(
                f"gather: column name(s) {sorted(clashes)} used twice among labels, metrics and "
                "the fixed columns key, status, reason; rename the label or metric"
            )
        columns = [*label_cols, *_BASE_COLUMNS, *metric_cols, *timing_cols]
        return pd.DataFrame.from_records(rows, columns=columns)

    def write_parquet(self, df: pd.DataFrame, name: str = "results.parquet") -> Path:
        """Atomically write ``df`` to ``<root>/<name>`` (hidden temp file, fsync, replace)."""
        final = self.root / name
        fd, tmp = _hidden_temp(self.root, final.name)
        os.close(fd)
        try:
            df.to_parquet(tmp, index=False)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.root)
        return final
