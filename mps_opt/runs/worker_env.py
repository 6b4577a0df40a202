"""Worker-process setup shared by every executor: one numba/BLAS thread per process (a sweep is parallel over
runs, so threads inside a run only oversubscribe the cores), then an optional warm-up call."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Optional

__all__ = ["SINGLE_THREAD_ENV", "Warmup", "init_worker"]

Warmup = Optional[Callable[[], Any]]

#: Environment that pins numba and the BLAS/OpenMP pools to one thread per worker process.
SINGLE_THREAD_ENV: Mapping[str, str] = MappingProxyType(
    {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
     "OPENBLAS_NUM_THREADS": "1"}
)


def init_worker(warmup: Warmup = None) -> None:
    """Run once in each worker process: single-threaded numba/BLAS, then ``warmup()`` if given.

    ``NUMBA_NUM_THREADS`` is only exported while numba is not imported yet: numba re-reads it at
    every compile and raises "Cannot set NUMBA_NUM_THREADS to a different value once the threads
    have been launched" if it changed after its pool started. ``numba.set_num_threads(1)`` masks
    the pool to one thread in either case.
    """
    numba_loaded = "numba" in sys.modules
    for name, value in SINGLE_THREAD_ENV.items():
        if name == "NUMBA_NUM_THREADS" and numba_loaded:
            continue
        os.environ[name] = value
    import numba

    numba.set_num_threads(1)
    if warmup is not None:
        warmup()
