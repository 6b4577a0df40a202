"""The study's executor: started on the first submitted run (a study whose records all exist starts no
workers), each worker warmed up once by a tiny simulation so the numba JIT / cache load is paid once."""

from __future__ import annotations

import functools
from collections.abc import Callable
from concurrent.futures import Executor, Future
from contextlib import AbstractContextManager, ExitStack
from typing import Any, TypeVar

from mps_opt.runs.executors import make_executor

__all__ = ["warmup_worker", "LazyExecutor", "study_executor", "LOCAL_KINDS"]

T = TypeVar("T")
LOCAL_KINDS = frozenset({"serial", "process", "dask-local"})
"""Executor kinds whose workers share this machine's file system (figure runs may use them)."""


def warmup_worker(scene: str, dims: tuple[int, ...]) -> None:
    """Run the scene for a few steps at its coarsest size once per dimension (JIT compile / cache load)."""
    from mps_opt.config import resolve
    from mps_opt.run import simulate
    from mps_opt.scenes import SCENES

    for dim in dims:
        simulate(resolve(scene, {"scene.dim": str(dim), **SCENES[scene].warmup, "run.end_time": "0.004"}))


class LazyExecutor(Executor):
    """Executor that enters ``factory()`` on the first ``submit`` and exits it on shutdown / exit."""

    def __init__(self, factory: Callable[[], AbstractContextManager[Executor]]) -> None:
        self._factory = factory
        self._stack = ExitStack()
        self._inner: Executor | None = None

    @property
    def started(self) -> bool:
        """True once the real executor has been created."""
        return self._inner is not None

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        if self._inner is None:
            self._inner = self._stack.enter_context(self._factory())
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._stack.close()

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        # hand the exception to the inner context so an interrupted sweep stops its workers
        return bool(self._stack.__exit__(exc_type, exc, tb))


def study_executor(kind: str, workers: int, scheduler: str | None, scene: str,
                   dims: tuple[int, ...]) -> LazyExecutor:
    """Lazy executor of ``kind`` whose workers are warmed up for ``scene`` in ``dims``."""
    warmup = functools.partial(warmup_worker, scene, dims)
    return LazyExecutor(lambda: make_executor(kind, workers, scheduler, warmup=warmup))
