"""Atomic file replacement for run outputs: write a hidden temporary file next to the target, then
os.replace, so a reader (ParaView, a resumed sweep) never sees a half-written file. The sweep store adds fsync
on top for records (mps_opt.runs.store)."""
from __future__ import annotations

import os
from pathlib import Path


def write_atomic(path: str | os.PathLike, payload: bytes | str) -> None:
    """Replace `path` by `payload` (str is UTF-8 encoded) via `.name.tmp-PID` in the same folder.

    A symlink is followed: the file it names is replaced and the link kept. A device, pipe or other non-regular
    file (e.g. /dev/stdout) is written in place: replacing it would swap the device node for a plain file."""
    target = Path(path)
    data = payload.encode("utf-8") if isinstance(payload, str) else payload
    if target.exists() and not target.is_file():
        with open(target, "wb") as fh:
            fh.write(data)
        return
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
