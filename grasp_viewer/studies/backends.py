"""Where a sweep's runs go: `process` (default), a local ProcessPoolExecutor (`workers=1` runs the jobs in
this process), or `ray`, Ray tasks on a local Ray (num_cpus = workers) or on the cluster at `address`
(a cluster needs grasp-viewer installed on every node and the perception cache folder on a filesystem
they all see). The tracker is deterministic, so both backends return the same metrics (only the timings
differ).

finished_tasks runs any picklable function over items on the same backends (a split's diff is one task
per sequence) and yields each result as it finishes, so a caller keeps what finished on Ctrl-C.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import multiprocessing
import multiprocessing.forkserver
import multiprocessing.resource_tracker
import os
import shutil
import signal
import socket
import tempfile
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, Literal, TypeVar

from grasp_viewer.studies.jobs import Job, JobResult, run_job
from grasp_viewer.support.interrupts import STOP_SIGNALS
from grasp_viewer.support.progress import progress_bar
from tracker.errors import InputError, first_line

Backend = Literal["process", "ray"]
BACKENDS: tuple[Backend, ...] = ("process", "ray")
RAY_MISSING = '--backend ray needs Ray, which is not installed: pip install "grasp-viewer[ray]"'
T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class SweepOptions:
    """The flags of the commands that fan many runs out (ablate, tune)."""

    json_path: Path | None = None
    backend: str = "process"
    workers: int | None = None
    address: str | None = None


def check_backend(backend: str, address: str | None) -> Backend:
    """The backend named, failing before any work when it cannot run (unknown, or Ray not installed)."""
    named = next((b for b in BACKENDS if b == backend), None)
    if named is None:
        raise InputError(f"--backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if address is not None and backend != "ray":
        raise InputError("--address is the Ray cluster's address: use it with --backend ray")
    if backend == "ray":
        _import_ray()
        if address is not None:
            _check_reachable(address)
    return named


def _check_reachable(address: str) -> None:
    """A quick TCP connect to the head, so that a wrong address fails in seconds (Ray retries for minutes)."""
    if address == "auto":
        return  # Ray finds the local cluster's address itself, and fails at once without one
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise InputError(f"--address {address!r}: expected HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as error:
        raise InputError(
            f"--address {address}: cannot reach a Ray head there ({error.strerror or error})"
        ) from None


def _import_ray() -> Any:
    # Ray phones home unless told not to; the new console output would interleave with our tables.
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    try:
        import ray
    except ImportError:
        raise InputError(RAY_MISSING) from None
    return ray


@contextlib.contextmanager
def ray_session(address: str | None, workers: int) -> Iterator[Any]:
    """Ray, connected: to `address`, or a local Ray of `workers` CPUs (no dashboard, logs in a temporary
    folder) that is shut down afterwards. A Ray this process already started (a notebook, tests) is used
    as it is and left running."""
    ray = _import_ray()
    if ray.is_initialized():
        yield ray
        return
    temporary = None
    if address is None:
        temporary = tempfile.mkdtemp(prefix="grasp-ray-")
        options: dict[str, Any] = {"num_cpus": workers, "include_dashboard": False, "_temp_dir": temporary}
    else:
        options = {"address": address}
    try:
        ray.init(**options, log_to_driver=False, logging_level=logging.WARNING)
    except ConnectionError as error:
        raise InputError(f"--address {address}: cannot connect to Ray ({first_line(error)})") from None
    try:
        yield ray
    finally:
        ray.shutdown()
        if temporary is not None:
            shutil.rmtree(temporary, ignore_errors=True)


def run_jobs(
    jobs: list[Job],
    *,
    backend: Backend = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    description: str = "runs",
) -> list[JobResult]:
    """Every job's result, in the order of `jobs`, whatever order they finish in."""
    results = dict(
        finished_tasks(
            run_job,
            jobs,
            backend=backend,
            workers=workers,
            address=address,
            progress=progress,
            description=description,
        )
    )
    return [results[i] for i in range(len(jobs))]


def finished_tasks(
    function: Callable[[T], R],
    items: list[T],
    *,
    backend: Backend = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    description: str = "runs",
    unit: str = "runs",
) -> Iterator[tuple[int, R]]:
    """(index of the item, function(item)) as each task finishes, on the backend; `function` and the
    items must pickle (a module-level function, plain data).

    Ctrl-C: tasks not started are cancelled; on the process pool the running ones end first (a
    terminal's Ctrl-C reaches the workers too, which stop their runs as a run stops) and those that
    ended with a result are yielded before KeyboardInterrupt is raised here, so a caller that keeps
    results keeps every finished one."""
    workers = max(1, workers or os.cpu_count() or 1)
    with progress_bar(description, len(items), progress, unit=unit) as advance:
        if backend == "ray":
            yield from _run_on_ray(function, items, workers, address, advance)
        elif workers == 1 or len(items) <= 1:
            for index, item in enumerate(items):
                yield index, function(item)
                advance()
        else:
            yield from _run_on_pool(function, items, workers, advance)


_busy = False
"""In a pool worker: whether it is running a task (a stop signal stops a task, not an idle worker)."""
_stopping = False
"""In a pool worker: whether its task was told to stop (once: a terminal's Ctrl-C reaches the worker and
the command forwards its stop too)."""


def _start_worker() -> None:
    # An idle worker that a stop signal reached would die with a traceback inside the pool's own loop; a
    # busy one gets KeyboardInterrupt, which stops its run at a frame boundary as in the main process. A
    # signal the command was started with ignored stays ignored here too (the forkserver passes it on).
    def interrupt(signum: int, frame: FrameType | None) -> None:
        global _stopping
        if _busy and not _stopping:
            _stopping = True
            raise KeyboardInterrupt

    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) != signal.SIG_IGN:
            signal.signal(signum, interrupt)


def _in_worker(function: Callable[[T], R], item: T) -> R:
    global _busy
    _busy = True
    try:
        return function(item)
    finally:
        _busy = False


def _run_on_pool(
    function: Callable[[T], R], items: list[T], workers: int, advance: Callable[[], None]
) -> Iterator[tuple[int, R]]:
    # forkserver: workers fork from a clean process (not from this one, which may hold model threads)
    # that has imported the tracker once for all of them.
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(items)), mp_context=context, initializer=_start_worker
    )
    pending: dict[Future[R], int] = {
        pool.submit(_in_worker, function, item): i for i, item in enumerate(items)
    }
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                index = pending.pop(future)
                result = future.result()
                advance()
                yield index, result
    except KeyboardInterrupt:
        # Ctrl-C in a terminal reached the workers too; SIGTERM or SIGHUP to this process alone did not:
        # each busy worker is told to stop its run, and the finished ones are kept.
        _stop_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)
        for future, index in pending.items():
            if future.done() and not future.cancelled() and future.exception() is None:
                yield index, future.result()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        del pool  # its queues' semaphores go with it (the resource tracker then has nothing left to free)
        _stop_helper_processes()


def _stop_helper_processes() -> None:
    """End the forkserver and the resource tracker the pool started: each would outlive the command until
    it noticed the command's end (the workers are gone by now). Both are started again on demand."""
    gc.collect()  # the pool's queues, in reference cycles: their semaphores are unregistered now
    multiprocessing.forkserver._forkserver._stop()
    multiprocessing.resource_tracker._resource_tracker._stop()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM to each live worker of the pool (each stops its task at a frame boundary, once)."""
    for process in list(getattr(pool, "_processes", {}).values()):
        if process.is_alive() and process.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(process.pid, signal.SIGTERM)


def _run_on_ray(
    function: Callable[[T], R],
    items: list[T],
    workers: int,
    address: str | None,
    advance: Callable[[], None],
) -> Iterator[tuple[int, R]]:
    with ray_session(address, workers) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(function)
        pending = {task.remote(item): i for i, item in enumerate(items)}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    # Out of `pending` before ray.get: a job that raised is finished, and cancelling a
                    # finished task below crashes Ray's core worker.
                    index = pending.pop(ref)
                    result = _ray_result(ray, ref)
                    advance()
                    yield index, result
        except BaseException:
            for ref in pending:
                ray.cancel(ref)
            raise


def _ray_result(ray: Any, ref: Any) -> Any:
    """ray.get, with a worker's InputError raised as itself (Ray's wrapper carries a remote traceback)."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as error:
        if isinstance(error.cause, InputError):
            raise InputError(str(error.cause)) from None
        raise
