"""``DirLock``: one process at a time uses a run directory (``flock`` on ``<root>/.lock``).

A sweep or report holds it for its whole life; the kernel drops a flock when its holder dies (SIGKILL
included), so a killed sweep never leaves a directory locked.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path
from typing import Any, Union

__all__ = ["DirLock", "DirBusyError", "LOCK_NAME"]

PathLike = Union[str, "os.PathLike[str]"]

#: Name of the lock file of a run directory (see ``DirLock``).
LOCK_NAME = ".lock"


class DirBusyError(RuntimeError):
    """Another process holds the lock of a run directory; ``pid`` is its pid (None if unknown)."""

    def __init__(self, root: Path, pid: int | None) -> None:
        self.root, self.pid = root, pid
        super().__init__(f"{root} is in use by another sweep (pid {pid if pid else '?'})")


def _lock_holder(fd: int) -> int | None:
    """The pid the holder wrote into the lock file (None while it has not yet, or if unreadable)."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


class DirLock:
    """Exclusive lock of a run directory: ``flock`` on ``<root>/.lock`` until ``release`` / exit.

    One process at a time may sweep or report a directory. ``acquire`` raises DirBusyError with the
    holder's pid (each holder writes its pid into the file) or, with ``wait=True``, blocks until the
    holder is done (``on_wait(pid)`` is called once before blocking). The kernel drops a flock when
    the holding process dies, even by SIGKILL, so a killed sweep never leaves the directory locked;
    the file itself stays (deleting it would race a process waiting on it). ``root`` must exist.
    """

    def __init__(self, root: PathLike) -> None:
        self.root = Path(root)
        self.path = self.root / LOCK_NAME
        self._fd: int | None = None

    def acquire(self, wait: bool = False, on_wait: Any = None) -> DirLock:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                if not wait:
                    raise DirBusyError(self.root, _lock_holder(fd)) from None
                if on_wait is not None:
                    on_wait(_lock_holder(fd))
                fcntl.flock(fd, fcntl.LOCK_EX)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def release(self) -> None:
        """Drop the lock (closing the file releases the flock)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)

    def __enter__(self) -> DirLock:
        return self if self._fd is not None else self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()
