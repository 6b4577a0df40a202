"""Executors for sweep runs behind one interface, ``concurrent.futures.Executor.submit``.

``make_executor(kind, workers)`` returns a context manager yielding the executor; kinds come from
the read-only registry ``EXECUTORS``:

* ``serial``     in-process, one run at a time (debugging, tests; tracebacks stay local)
* ``process``    ``HealingProcessPool``: a ``ProcessPoolExecutor`` on the "spawn" start method (no
                 fork of a process whose numba/OpenMP threads are running) that is rebuilt when a
                 worker process dies, the affected calls resubmitted (``WORKER_RETRIES`` per call)
* ``dask-local`` a ``LocalCluster`` of single-threaded worker processes on 127.0.0.1
* ``dask``       joins an existing dask.distributed scheduler (``scheduler="tcp://host:8786"`` or a
                 scheduler-file ``*.json``)

Every worker process runs ``init_worker`` once: one numba/BLAS thread per process (a sweep is
parallel over runs, so threads inside a run only oversubscribe the cores), then an optional
picklable ``warmup()`` callable (e.g. trigger the numba JIT compile once per worker). Process-pool
workers also end themselves when the sweep process is gone (``exit_with_parent``), so a killed sweep
(SIGKILL included) leaves no orphaned workers.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Executor, Future
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from types import MappingProxyType
from typing import Any, Optional, TypeVar

from mps_opt.runs.healing_pool import (  # re-exported: the process executor's pool and its limits
    ORPHAN_POLL_S, UNBLAMED_BREAKAGES, WORKER_RETRIES, HealingProcessPool, WorkerDiedError, exit_with_parent,
)
from mps_opt.runs.worker_env import SINGLE_THREAD_ENV, Warmup, init_worker

__all__ = [
    "EXECUTORS",
    "SINGLE_THREAD_ENV",
    "HealingProcessPool",
    "SerialExecutor",
    "WorkerDiedError",
    "WORKER_RETRIES",
    "UNBLAMED_BREAKAGES",
    "ORPHAN_POLL_S",
    "exit_with_parent",
    "init_worker",
    "make_executor",
]

log = logging.getLogger(__name__)

T = TypeVar("T")
#: factory(workers, scheduler, warmup) -> context manager yielding an Executor
ExecutorFactory = Callable[[int, Optional[str], Warmup], AbstractContextManager[Executor]]


class SerialExecutor(Executor):
    """Runs each call in the calling thread at ``submit`` time; returns an already-done Future.

    ``max_in_flight = 1`` tells the driver to submit one run at a time, so each record is written
    as soon as its run finishes (not after the whole sweep).
    """

    max_in_flight = 1

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: Future[T] = Future()
        future.set_running_or_notify_cancel()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # KeyboardInterrupt/SystemExit propagate to the caller
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


# --------------------------------------------------------------------------- factories


@contextmanager
def _serial(workers: int, scheduler: str | None, warmup: Warmup) -> Iterator[Executor]:
    """In-process executor; ``workers`` is ignored and thread settings are left untouched."""
    if warmup is not None:
        warmup()
    executor = SerialExecutor()
    try:
        yield executor
    finally:
        executor.shutdown()


@contextmanager
def _process(workers: int, scheduler: str | None, warmup: Warmup) -> Iterator[Executor]:
    """HealingProcessPool of ``workers``; leaving by an exception (also one raised while waiting
    for the last runs) terminates its workers."""
    pool = HealingProcessPool(workers, warmup)
    try:
        yield pool
        pool.shutdown(wait=True)
    except BaseException:
        pool.abort()
        raise


@contextmanager
def _dask_session(client: Any, warmup: Warmup) -> Iterator[Executor]:
    """Initialise the client's current workers and yield its concurrent.futures executor.

    ``pure=False``: two submissions of the same (function, config) are two tasks, not one
    de-duplicated key.
    """
    client.run(init_worker, warmup)
    executor = client.get_executor(pure=False)
    try:
        yield executor
    except BaseException:
        executor.shutdown(wait=False)  # cancels the outstanding tasks
        raise
    executor.shutdown(wait=True)


@contextmanager
def _dask_local(workers: int, scheduler: str | None, warmup: Warmup) -> Iterator[Executor]:
    """LocalCluster of ``workers`` single-threaded processes; closed on exit.

    The single-thread environment is passed as the nannies' ``env`` so it is set in every worker
    process (also after a nanny restart) without changing this process's environment.
    """
    from distributed import Client, LocalCluster

    with LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        # no dashboard; the scheduler's always-on HTTP routes get a free loopback port instead of
        # taking 8787 from a dashboard the user may be running
        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
        env=dict(SINGLE_THREAD_ENV),
    ) as cluster, Client(cluster) as client:
        client.wait_for_workers(workers)
        with _dask_session(client, warmup) as executor:
            yield executor


@contextmanager
def _dask_join(scheduler: str, warmup: Warmup) -> Iterator[Executor]:
    from distributed import Client

    if scheduler.endswith(".json") and Path(scheduler).is_file():
        client_cm = Client(scheduler_file=scheduler)
    else:
        client_cm = Client(scheduler)
    with client_cm as client:
        nthreads = client.nthreads()
        if not nthreads:
            log.warning("dask scheduler %s has no workers yet; workers that join later skip "
                        "init_worker (start them with NUMBA_NUM_THREADS=1)", scheduler)
        multi = sorted(w for w, n in nthreads.items() if n > 1)
        if multi:
            log.warning("dask workers %s run several threads; use --nthreads 1 so runs do not "
                        "share a process", multi)
        with _dask_session(client, warmup) as executor:
            yield executor


def _dask(workers: int, scheduler: str | None, warmup: Warmup) -> AbstractContextManager[Executor]:
    """Join an existing cluster; its size, not ``workers``, sets the parallelism."""
    if not scheduler:
        raise ValueError(
            "executor kind 'dask' joins an existing dask.distributed cluster: pass "
            "scheduler='tcp://HOST:8786' (or a scheduler-file path *.json); use kind "
            "'dask-local' to start a cluster on this machine"
        )
    return _dask_join(scheduler, warmup)


#: kind -> factory(workers, scheduler, warmup); read-only.
EXECUTORS: Mapping[str, ExecutorFactory] = MappingProxyType(
    {"serial": _serial, "process": _process, "dask-local": _dask_local, "dask": _dask}
)


def make_executor(
    kind: str, workers: int, scheduler: str | None = None, *, warmup: Warmup = None
) -> AbstractContextManager[Executor]:
    """Context manager yielding an executor of ``kind`` (see ``EXECUTORS``) with ``workers``.

    ``warmup`` is a picklable zero-argument callable (module-level function or
    ``functools.partial`` of one) run once per worker after the thread setup. Exiting the context
    waits for submitted runs; leaving it by an exception cancels them and stops the workers.
    """
    try:
        factory = EXECUTORS[kind]
    except KeyError:
        raise ValueError(
            f"unknown executor kind {kind!r}; allowed: {', '.join(sorted(EXECUTORS))}"
        ) from None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    return factory(workers, scheduler, warmup)
