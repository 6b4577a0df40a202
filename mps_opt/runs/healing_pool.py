"""``HealingProcessPool``: a process pool ("spawn" start method) that survives the death of its workers.

A ``ProcessPoolExecutor`` whose worker dies (segfault, OOM killer, kill -9) is broken for good; this pool
starts a new one and resubmits the affected calls (``WORKER_RETRIES`` per call, charged only to the calls
that ran in the dead workers), and fails a call that keeps killing its worker with ``WorkerDiedError``.
Its workers also end themselves when the sweep process is gone (``exit_with_parent``), so a killed sweep
(SIGKILL included) leaves no orphaned workers. Used by the ``process`` executor (mps_opt.runs.executors).
"""

from __future__ import annotations

import functools
import itertools
import logging
import multiprocessing
import multiprocessing.connection
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, InvalidStateError, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, TypeVar

from mps_opt.runs.worker_env import Warmup, init_worker

__all__ = ["HealingProcessPool", "WorkerDiedError", "WORKER_RETRIES", "UNBLAMED_BREAKAGES", "ORPHAN_POLL_S",
           "exit_with_parent", "abort_pool"]

log = logging.getLogger(__name__)

T = TypeVar("T")


def abort_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued runs and stop running workers (used when the sweep is interrupted)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if callable(terminate):
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())  # CPython <= 3.13
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()


#: Re-submissions of a call whose worker process died while running it; one more death fails it.
WORKER_RETRIES = 2
#: Pool breakages in a row that no running call can be blamed for (a worker dying in start-up /
#: warm-up, or while idle) with no call finishing in between, before the affected calls fail.
UNBLAMED_BREAKAGES = 3
#: Seconds between a pool worker's checks that the sweep process (its parent) is still alive.
ORPHAN_POLL_S = 1.0


class WorkerDiedError(RuntimeError):
    """The worker process running a call died (crash, OOM killer, kill -9) on every attempt."""


def _watch_parent(parent_pid: int, interval: float) -> None:
    while os.getppid() == parent_pid:
        time.sleep(interval)
    os._exit(1)  # the sweep is gone: nobody will read this worker's results


def exit_with_parent(parent_pid: int, interval: float = ORPHAN_POLL_S) -> threading.Thread:
    """End this process (``os._exit(1)``) within ``interval`` s of ``parent_pid`` ceasing to be its parent.

    A dead parent's children are re-parented (to init or a subreaper), so ``os.getppid()`` changes;
    a daemon thread polls it. This works however the parent died (SIGKILL included), unlike cleanup
    in the parent; ``prctl(PR_SET_PDEATHSIG)`` is not used because it fires when the parent
    *thread* that spawned the worker exits, and pools are rebuilt from a helper thread.
    """
    thread = threading.Thread(target=_watch_parent, args=(parent_pid, interval),
                              name="exit-with-parent", daemon=True)
    thread.start()
    return thread


# The queue a pool worker reports the start of each call to, and its pool's "broken" flag. Worker-process
# state, set once by the pool's initializer: multiprocessing objects can only reach a worker at its creation.
_STARTED: Any = None
_HALTED: Any = None


class _PoolHalted(RuntimeError):
    """The call was not started: its pool had already broken (its outcome is discarded anyway)."""


def _init_pool_worker(started: Any, halted: Any, parent_pid: int, warmup: Warmup) -> None:
    """Initializer of HealingProcessPool workers: parent watch, start reports, ``init_worker``."""
    global _STARTED, _HALTED
    exit_with_parent(parent_pid)
    _STARTED, _HALTED = started, halted
    init_worker(warmup)


def _tracked_call(token: int, fn: Callable[..., T], args: tuple, kwargs: dict) -> T:
    """Worker side of a pool call: refuse it if the pool broke meanwhile, else report (pid, token) --
    so a dying worker's call is known -- and run it.

    The refusal matters: CPython fails a broken pool's futures *before* it terminates the surviving
    workers, and in between a surviving worker may take the next call off the pool's call queue. Run,
    it would be run a second time after the resubmission.
    """
    if _HALTED is not None and _HALTED.value:
        raise _PoolHalted("pool broken before the call started")
    if _STARTED is not None:
        _STARTED.put((os.getpid(), token))  # one small pipe write: atomic, done before fn runs
    return fn(*args, **kwargs)


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def _dead_workers(pool: ProcessPoolExecutor) -> dict[int, int | None]:
    """pid -> exit code of the pool's workers that have ended (CPython internals; {} if unknown).

    Called from the broken pool's done-callbacks, which CPython runs before it terminates the
    surviving workers, so only the workers that died on their own are found. A worker's pipe closes
    a moment before it can be reaped, hence the short wait for its exit code.
    """
    try:
        procs = list((getattr(pool, "_processes", None) or {}).items())
        ended = set(multiprocessing.connection.wait([p.sentinel for _, p in procs], timeout=0))
        dead = {pid: p for pid, p in procs if p.sentinel in ended}
        deadline = time.monotonic() + 0.5
        while any(p.exitcode is None for p in dead.values()) and time.monotonic() < deadline:
            time.sleep(0.005)
        return {pid: p.exitcode for pid, p in dead.items()}
    except (RuntimeError, ValueError, OSError):  # dict changed size, process closed...
        return {}


def _settle(outer: Future, inner: Future | None = None, exc: BaseException | None = None) -> None:
    """Copy ``inner``'s outcome (or ``exc``) to ``outer`` unless the caller cancelled it meanwhile."""
    try:
        if exc is not None:
            outer.set_exception(exc)
        elif inner is not None and inner.exception() is not None:
            outer.set_exception(inner.exception())
        elif inner is not None:
            outer.set_result(inner.result())
    except InvalidStateError:
        pass


@dataclass(eq=False)
class _Call:
    """One submitted call: what to run, the caller's future and the attempts so far."""

    token: int
    fn: Callable[..., Any]
    args: tuple
    kwargs: dict
    outer: Future
    inner: Future | None = None
    deaths: int = 0
    last_death: str = ""


@dataclass(eq=False)
class _Generation:
    """One ProcessPoolExecutor of a HealingProcessPool and the queue its workers report starts to."""

    pool: ProcessPoolExecutor
    started: Any
    halted: Any  # shared byte (no lock: a killed worker cannot hold it): 1 once the pool broke
    running: dict[int, int] = field(default_factory=dict)  # worker pid -> token it last started
    blamed: dict[int, str] | None = None  # set when it broke: token -> how its worker died
    dead: dict[int, int | None] | None = None  # set when it broke: pid -> exit code of dead workers

    def drain(self) -> None:
        """Read the start reports that arrived (keeps the pipe from filling up)."""
        try:
            while not self.started.empty():
                pid, token = self.started.get()
                self.running[pid] = token
        except (OSError, EOFError, ValueError):
            pass

    def finished(self, token: int) -> None:
        for pid in [p for p, t in self.running.items() if t == token]:
            del self.running[pid]


class HealingProcessPool(Executor):
    """Process pool ("spawn", ``init_worker`` in every worker) that survives the death of workers.

    A ``ProcessPoolExecutor`` whose worker dies (segfault, OOM killer, kill -9) is broken for good:
    all its queued and running futures fail with BrokenProcessPool and it refuses new work. This
    wrapper then starts a new pool (workers run ``init_worker`` / warm-up again) and resubmits the
    affected calls; the caller's futures only see the final outcome. Each call reports its worker's
    pid when it starts, so a breakage is charged only to the call(s) running in the worker(s) that
    died; calls that were queued or ran in surviving workers are resubmitted free. A call charged
    ``retries + 1`` times fails with WorkerDiedError ("worker process died 3 times ..."). Breakages
    nobody can be charged for (a worker dying at start-up or while idle) are retried until
    ``unblamed`` happen in a row with no call finishing; then the affected futures fail with the
    BrokenProcessPool (the run is lost, not failed). Cancelling a future drops the call (a running
    call finishes in its worker, its result is discarded).

    A helper thread rebuilds pools and moves results to the caller's futures: the pool's own
    callbacks only queue events, as CPython >= 3.12 runs them holding the pool's lock.
    """

    def __init__(self, workers: int, warmup: Warmup = None, *, retries: int = WORKER_RETRIES,
                 unblamed: int = UNBLAMED_BREAKAGES) -> None:
        self.workers, self.retries, self.unblamed = workers, retries, unblamed
        self.restarts = 0  # pools rebuilt so far
        self._warmup = warmup
        self._ctx = multiprocessing.get_context("spawn")
        self._lock = threading.RLock()
        self._events: queue.SimpleQueue = queue.SimpleQueue()
        self._calls: dict[int, _Call] = {}
        self._tokens = itertools.count()
        self._closed = self._aborted = False
        self._streak = 0  # unblamed breakages since the last finished call
        self._gen = self._new_generation()
        self._helper = threading.Thread(target=self._supervise, name="healing-pool", daemon=True)
        self._helper.start()

    # ---- public

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot schedule new futures after shutdown")
            call = _Call(next(self._tokens), fn, args, kwargs, Future())
            self._calls[call.token] = call
            try:
                self._dispatch(call)
            except BaseException:
                del self._calls[call.token]
                raise
        call.outer.add_done_callback(functools.partial(self._cancel_inner, call))
        return call.outer

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._closed = True
            outers = [c.outer for c in self._calls.values()]
        if cancel_futures:
            for outer in outers:
                outer.cancel()
        if wait:
            wait_futures(outers)  # pools may still be rebuilt meanwhile
        self._stop_helper()
        with self._lock:
            pool = self._gen.pool
        pool.shutdown(wait=wait, cancel_futures=cancel_futures)

    def abort(self) -> None:
        """Cancel every call and terminate the workers (the sweep was interrupted)."""
        with self._lock:
            self._closed = self._aborted = True
            calls = list(self._calls.values())
            self._calls.clear()
            pool = self._gen.pool
        for call in calls:
            call.outer.cancel()
        abort_pool(pool)
        self._stop_helper(timeout=5.0)

    # ---- internals (the lock is held wherever the state is touched)

    def _new_generation(self) -> _Generation:
        started = self._ctx.SimpleQueue()  # fresh per pool: a killed writer may hold the old one's lock
        halted = self._ctx.RawValue("b", 0)
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                   initializer=_init_pool_worker,
                                   initargs=(started, halted, os.getpid(), self._warmup))
        return _Generation(pool, started, halted)

    def _replace(self, gen: _Generation) -> _Generation:
        """The current generation, after replacing ``gen`` by a new pool if it still is current."""
        if gen is self._gen:
            self._gen = self._new_generation()
            self.restarts += 1
            gen.pool.shutdown(wait=False)  # already broken: its manager thread cleans up
        return self._gen

    def _dispatch(self, call: _Call) -> None:
        gen = self._gen
        submit = functools.partial(_tracked_call, call.token, call.fn, call.args, call.kwargs)
        try:
            inner = gen.pool.submit(submit)
        except BrokenProcessPool:  # broke since the last event: its futures' events follow
            gen = self._replace(gen)
            inner = gen.pool.submit(submit)
        call.inner = inner
        inner.add_done_callback(functools.partial(self._inner_done, call, gen))

    @staticmethod
    def _cancel_inner(call: _Call, outer: Future) -> None:
        if outer.cancelled() and call.inner is not None:
            call.inner.cancel()

    def _inner_done(self, call: _Call, gen: _Generation, inner: Future) -> None:
        """Done-callback of a pool future (pool's thread): on breakage stop the surviving workers from
        starting more calls and note the dead workers (once per pool), then queue the event."""
        dead = None
        if not inner.cancelled() and isinstance(inner.exception(), BrokenProcessPool):
            gen.halted.value = 1
            if gen.dead is None:  # callbacks run one after another in the pool's manager thread
                gen.dead = _dead_workers(gen.pool)
            dead = gen.dead
        self._events.put((call, gen, inner, dead))

    def _stop_helper(self, timeout: float | None = None) -> None:
        self._events.put(None)
        if threading.current_thread() is not self._helper:
            self._helper.join(timeout)

    def _supervise(self) -> None:
        while (event := self._events.get()) is not None:
            call = event[0]
            try:
                self._handle(*event)
            except BaseException as exc:  # noqa: BLE001 - a caller must never wait forever
                log.exception("process pool: cannot handle the outcome of a call")
                with self._lock:
                    self._calls.pop(call.token, None)
                _settle(call.outer, exc=exc)

    def _handle(self, call: _Call, gen: _Generation, inner: Future,
                dead: dict[int, int | None] | None) -> None:
        with self._lock:
            gen.drain()
            if call.outer.done() or self._aborted:  # cancelled by the caller / aborted
                self._calls.pop(call.token, None)
                call.outer.cancel()
                return
            if inner.cancelled() or not isinstance(inner.exception(), BrokenProcessPool):
                self._streak = 0
                gen.finished(call.token)
                self._calls.pop(call.token, None)
                if inner.cancelled():
                    call.outer.cancel()
                else:
                    _settle(call.outer, inner)
                return
            self._broken(call, gen, dead or {}, inner.exception())

    def _broken(self, call: _Call, gen: _Generation, dead: dict[int, int | None],
                exc: BaseException) -> None:
        """One call of a broken pool: charge it if it ran in a dead worker, then resubmit or fail."""
        if gen.blamed is None:  # first event of this breakage
            gen.blamed = {gen.running[pid]: _describe_exit(code) for pid, code in dead.items()
                          if gen.running.get(pid) in self._calls}
            if not gen.blamed:
                self._streak += 1
            log.warning("process pool: worker(s) %s died (%s); restarting the pool and resubmitting "
                        "the calls it held", ", ".join(map(str, dead)) or "?",
                        "; ".join(_describe_exit(c) for c in dead.values()) or "cause unknown")
        self._replace(gen)
        if call.token in gen.blamed:
            call.deaths += 1
            call.last_death = gen.blamed[call.token]
            if call.deaths > self.retries:
                self._calls.pop(call.token, None)
                _settle(call.outer, exc=WorkerDiedError(
                    f"worker process died {call.deaths} times running it (last: {call.last_death}; "
                    f"BrokenProcessPool: {exc})"))
                return
        elif self._streak > self.unblamed:
            self._calls.pop(call.token, None)
            _settle(call.outer, exc=BrokenProcessPool(
                f"process pool broke {self._streak} times in a row with no run to blame (workers "
                f"dying at start-up or warm-up?): {exc}"))
            return
        self._dispatch(call)
