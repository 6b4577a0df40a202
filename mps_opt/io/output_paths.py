"""Checks that a single run's outputs (--out folder, --json file) can be written, made before any compute
(a run that cannot save its result must not start)."""

from __future__ import annotations

import os
from pathlib import Path

from mps_opt.config import ConfigError

__all__ = ["RUN_DIR_FILES", "check_json_path", "check_out_dir", "os_reason"]


RUN_DIR_FILES = ("config.toml", "record.json", "timeseries.csv", "run.pvd")
"""Files simulate() writes into --out (io.rundir.RunWriter), besides the snapshots/ folder."""


def os_reason(exc: OSError) -> str:
    """'Permission denied: /x/y' from an OSError (strerror and file name, without the errno prefix)."""
    where = f": {exc.filename}" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"


def _probe_write(folder: Path) -> None:
    """Create and delete a hidden file in `folder`: the only check of writability that also holds for root, ACLs
    and read-only mounts (os.access does not). OSError if it cannot be written."""
    import tempfile

    with tempfile.NamedTemporaryFile(dir=folder, prefix=".mps-write-check-"):
        pass


def check_json_path(path: str | None) -> None:
    """ConfigError unless the record can be written to --json `path`: '-', an existing non-regular file one may
    write (e.g. /dev/stdout, written in place), or a file in an existing, writable folder (written atomically
    there; through a symlink, the folder of the file it names)."""
    if path is None or path == "-":
        return
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"--json {path}: is a directory; give a file name")
    if p.exists() and not p.is_file():
        if not os.access(p, os.W_OK):
            raise ConfigError(f"--json {path}: not writable")
        return
    folder = Path(os.path.realpath(p)).parent if p.is_symlink() else p.parent
    if not folder.is_dir():
        what = "is not a directory" if folder.exists() else "does not exist"
        raise ConfigError(f"--json {path}: folder {folder} {what}")
    try:
        _probe_write(folder)
    except OSError as exc:
        raise ConfigError(f"--json {path}: cannot write in folder {folder} ({os_reason(exc)})") from None


def check_out_dir(path: str | None) -> None:
    """ConfigError unless --out `path` is a writable directory, which it creates (with snapshots/) as the run
    would; refused too when one of the run's output names there is taken by a directory."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"--out {path}: exists and is not a directory")
    try:
        (p / "snapshots").mkdir(parents=True, exist_ok=True)
        _probe_write(p)
    except OSError as exc:
        raise ConfigError(f"--out {path}: cannot create or write the run directory ({os_reason(exc)})") from None
    taken = [name for name in RUN_DIR_FILES if (p / name).is_dir()]
    if taken:
        raise ConfigError(f"--out {path}: {', '.join(taken)} exist(s) there as a directory")
