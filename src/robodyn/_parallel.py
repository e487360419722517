"""Split a batch over threads; compiled kernels release the GIL (nogil), so threads run in parallel."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

from .errors import DataError

_state = {"threads": max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)),
          "pool": None}

#: batches smaller than this run on the calling thread
MIN_PARALLEL_BATCH = 128


def num_threads() -> int:
    """Threads used for batched calls (default: the CPUs this process may run on)."""
    return _state["threads"]


def set_num_threads(n: int) -> None:
    """Use `n` threads for batched calls (1 disables threading)."""
    if int(n) < 1:
        raise DataError(f"number of threads must be at least 1, got {n}")
    _state["threads"] = int(n)
    if _state["pool"] is not None:
        _state["pool"].shutdown(wait=False)
        _state["pool"] = None


def split_run(n: int, run: Callable[[int, int], object]) -> list:
    """Call run(start, stop) over contiguous chunks of range(n), in parallel when n is large."""
    threads = min(_state["threads"], max(1, n // (MIN_PARALLEL_BATCH // 2)))
    if threads <= 1 or n < MIN_PARALLEL_BATCH:
        return [run(0, n)]
    if _state["pool"] is None:
        _state["pool"] = ThreadPoolExecutor(max_workers=_state["threads"] - 1, thread_name_prefix="robodyn")
    bounds = [(n * t // threads, n * (t + 1) // threads) for t in range(threads)]
    futures = [_state["pool"].submit(run, s, e) for s, e in bounds[1:]]
    first = run(*bounds[0])
    return [first] + [f.result() for f in futures]
