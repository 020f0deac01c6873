"""A worker pool sized to the machine, for the perception that runs once per box (GrabCut on a detection's
or a track's box).

Threads, not processes: OpenCV releases the GIL while it computes, so threads use every core without
pickling a frame's image for each box, and the pool is ready at once (a process pool's start costs more
than a short sequence's GrabCut). Results come back in the order of the inputs, and each task depends
only on its own input (GrabCut reseeds OpenCV's RNG, which is per thread, before every box), so a run
with a pool gives exactly what a run with one worker gives.

The models that run once per frame (YOLOX and ReID through onnxruntime, Depth Anything and EfficientTAM
through torch) already spread one call over every core (intra-op threads, `cpu_threads()`).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")

WORKERS_ENV = "GRASP_WORKERS"
"""Environment variable that overrides the worker count (1: no pool)."""

_pools: dict[int, ThreadPoolExecutor] = {}
_lock = threading.Lock()


def usable_cpus() -> int:
    """The cores this process may run on (its affinity, which honours container CPU limits)."""
    counter = getattr(os, "process_cpu_count", None)  # Python 3.13+
    if counter is not None:
        return max(1, counter() or 1)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def worker_count(workers: int | None = None) -> int:
    """The given count, else $GRASP_WORKERS, else the usable cores."""
    if workers is None:
        text = os.environ.get(WORKERS_ENV, "").strip()
        workers = int(text) if text.isdigit() else usable_cpus()
    return max(1, workers)


def ordered_map(
    function: Callable[[Item], Result], items: Iterable[Item], workers: int | None = None
) -> list[Result]:
    """[function(item) for item in items], on a shared pool of worker_count(workers) threads; in order."""
    items = list(items)
    count = min(worker_count(workers), len(items))
    if count <= 1:
        return [function(item) for item in items]
    return list(_pool(worker_count(workers)).map(function, items))


def _pool(size: int) -> ThreadPoolExecutor:
    with _lock:
        if size not in _pools:
            _pools[size] = ThreadPoolExecutor(max_workers=size, thread_name_prefix="perception")
        return _pools[size]
