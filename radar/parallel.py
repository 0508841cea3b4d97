"""A thread pool for independent array work (numpy and scipy.fft release the GIL)."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np
from threadpoolctl import ThreadpoolController

T = TypeVar("T")
R = TypeVar("R")


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def n_workers(workers: int | None) -> int:
    """Threads that ``workers`` asks for: None is all cores, at least one."""
    return default_workers() if workers is None else max(1, int(workers))


def blocks(n: int, size: int) -> list[slice]:
    """``0..n`` in consecutive slices of ``size`` (the last one shorter): tasks that do not
    depend on the number of threads, so neither does the result."""
    return [slice(i, min(n, i + size)) for i in range(0, n, size)]


def parallel_map(fn: Callable[[T], R], items: Iterable[T], workers: int | None = None) -> list[R]:
    """``[fn(x) for x in items]``, on ``workers`` threads (None: all cores), in order.

    The threads run under the caller's numpy error state (``np.errstate`` is per thread).
    """
    items = list(items)
    workers = n_workers(workers)
    if workers == 1 or len(items) <= 1:
        return [fn(x) for x in items]
    err = np.geterr()

    def call(x: T) -> R:
        with np.errstate(**err):
            return fn(x)

    with ThreadPoolExecutor(min(workers, len(items))) as pool:
        return list(pool.map(call, items))


@functools.cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def blas_single_threaded():
    """Context in which every BLAS call runs on one thread: this package threads its own work.

    A threaded BLAS (numpy's OpenBLAS) keeps its workers spinning for a while after each
    call, on the cores that :func:`parallel_map`'s threads need next, and concurrent calls
    into it serialise. Measured on a 2-core machine: the +-50 m/s acquisition dwell costs
    about 8 % less on both cores with BLAS on one thread. The limit is process-wide while
    the context is open.
    """
    return _controller().limit(limits=1, user_api="blas")
