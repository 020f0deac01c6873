"""Sweeps: many independent tracker runs (one sequence, one config each) on cached perception, and searches.

A Job is plain picklable data: the sequence as a spec to re-open (source, seed, frames), the config as a
dict, the perception flags. Perception is computed once per sequence in this process (prepare_perception)
before the jobs fan out, so workers only read the detections, depth, masks and embeddings from the cache.
(The answers to the tracker's own box prompts depend on the config; workers add them to the prompt
cache, whose chunks are replaced atomically: two workers racing on a chunk at worst recompute an answer.)
Backends:

- `process` (default): a local ProcessPoolExecutor; `workers=1` runs the jobs in this process.
- `ray`: Ray tasks on a local Ray (num_cpus = workers) or on the cluster at `address`. A cluster needs
  grasp-viewer installed on every node and the perception cache folder on a filesystem they all see.

The tracker is deterministic, so both backends return the same metrics (only the timings differ).

finished_tasks runs any picklable function over items on the same backends (a split's diff is one
task per sequence) and yields each result as it finishes, so a caller keeps what finished on Ctrl-C.

Searches (search_trials, run_search) draw the trials here, seeded (random) or as a grid, and evaluate them
on the process pool or through Ray Tune (the same trials as points_to_evaluate), HOTA the objective.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import logging
import multiprocessing
import os
import shutil
import signal
import socket
import tempfile
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, Literal, TypeVar

import numpy as np

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.config_fields import config_field, config_fields, parse_value
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, SequenceSpec, track
from grasp_viewer.support.progress import progress_bar
from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.metrics import SequenceMetrics, combine_sequences
from tracker.perception.cache import default_cache_root

Backend = Literal["process", "ray"]
BACKENDS: tuple[Backend, ...] = ("process", "ray")
SearchKind = Literal["random", "grid"]
RAY_MISSING = '--backend ray needs Ray, which is not installed: pip install "grasp-viewer[ray]"'
OBJECTIVE = "HOTA"
T = TypeVar("T")
R = TypeVar("R")
SCORES = ("HOTA", "AssA", "IDF1")
"""The scores a sweep's tables, CSV and plots show for each row or trial (in percent)."""


# --- jobs -----------------------------------------------------------------------------------------------
def expand_sequences(
    specs: list[str], seed: int | None, frames: int | None
) -> list[tuple[SequenceSpec, Sequence]]:
    """Every sequence the user named (a split names several), each with the spec that re-opens it.

    Paths become absolute: workers (Ray Tune's trials above all) may run in another folder.
    """
    expanded: list[tuple[SequenceSpec, Sequence]] = []
    names: set[str] = set()
    for spec in specs:
        absolute = str(Path(spec).resolve()) if Path(spec).exists() else spec
        for sequence in open_sequences(absolute, seed=seed, frames=frames):
            if sequence.info.name in names:
                raise InputError(f"{spec}: sequence {sequence.info.name!r} is given twice")
            names.add(sequence.info.name)
            expanded.append((SequenceSpec.of(sequence, frames), sequence))
    return expanded


def sequences_with_gt(
    specs: list[str], seed: int | None, frames: int | None
) -> list[tuple[SequenceSpec, Sequence]]:
    """The named sequences; InputError for one without ground truth (a sweep's rows are metrics)."""
    sequences = expand_sequences(specs, seed, frames)
    for _, sequence in sequences:
        if sequence.ground_truth is None:
            raise InputError(
                f"{sequence.source}: no ground truth (gt/gt.txt); ablations and searches need metrics"
            )
    return sequences


@dataclass(frozen=True)
class Job:
    """One tracker run: `label` names the row or trial it belongs to."""

    label: str
    sequence: SequenceSpec
    config: dict[str, Any]
    perception: PerceptionChoice
    benchmark: str | None = None


@dataclass(frozen=True)
class JobResult:
    label: str
    sequence: str
    metrics: SequenceMetrics
    frames: int
    tracker_seconds: float


def run_job(job: Job) -> JobResult:
    """Run one job (in a worker): re-open the sequence and its cached perception, track, evaluate."""
    sequence = job.sequence.open()
    request = RunRequest(
        sequence,
        TrackerConfig.from_dict(job.config),
        job.perception,
        last_frame=job.sequence.frames,
        benchmark=job.benchmark,
        progress=False,
    )
    outcome = track(request)
    if outcome.interrupted:
        # A run keeps a stopped run's frames; a sweep row of part of a sequence would be wrong.
        raise KeyboardInterrupt
    if outcome.metrics is None:
        raise InputError(f"{sequence.source}: no ground truth to evaluate against")
    return JobResult(
        job.label, sequence.info.name, outcome.metrics, outcome.frames_done, outcome.tracker_seconds
    )


def perception_config(configs: list[TrackerConfig]) -> TrackerConfig:
    """A config whose perception holds every component any of `configs` needs.

    build_perception chooses components from needs_depth, projection and appearance only; the cached
    value of a component does not depend on the config, so each job's perception is a subset of this one.
    """
    needs_depth = any(c.needs_depth for c in configs)
    return TrackerConfig(
        depth_state=needs_depth,
        projection="mask" if any(c.needs_depth and c.projection == "mask" for c in configs) else "box",
        appearance=any(c.appearance for c in configs),
    )


def prepare_perception(
    sequences: list[tuple[SequenceSpec, Sequence]],
    choice: PerceptionChoice,
    configs: list[TrackerConfig],
    *,
    progress: bool,
) -> PerceptionChoice:
    """Compute (or find) every sequence's perception in the cache, once; returns the choice jobs use
    (explicit cache folder, no recompute: workers only read what was computed here)."""
    if choice.no_cache:
        return choice  # nothing can be shared: every job computes its own perception
    choice = dataclasses.replace(choice, cache_dir=Path(choice.cache_dir or default_cache_root()).resolve())
    union = perception_config(configs)
    for spec, sequence in sequences:
        perception = build_perception(sequence, choice, union)
        length = sequence.info.length if spec.frames is None else min(spec.frames, sequence.info.length)
        frames = perception.frames(sequence, last=length)
        label = f"perception {sequence.info.name}"
        with progress_bar(label, length, progress) as advance, contextlib.closing(frames):
            for _ in frames:
                advance()
    return dataclasses.replace(choice, recompute=False)


# --- backends -------------------------------------------------------------------------------------------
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
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise InputError(f"--address {address}: cannot connect to Ray ({first_line})") from None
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
"""In a pool worker: whether it is running a task (SIGINT stops a task, not an idle worker)."""


def _start_worker() -> None:
    # An idle worker that Ctrl-C reached would die with a traceback inside the pool's own loop; a busy
    # one gets KeyboardInterrupt, which stops its run at a frame boundary as in the main process.
    def interrupt(signum: int, frame: FrameType | None) -> None:
        if _busy:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)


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
    with ProcessPoolExecutor(
        max_workers=min(workers, len(items)), mp_context=context, initializer=_start_worker
    ) as pool:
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
            pool.shutdown(wait=True, cancel_futures=True)
            for future, index in pending.items():
                if future.done() and not future.cancelled() and future.exception() is None:
                    yield index, future.result()
            raise
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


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


# --- rows -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Summary:
    """A row of a sweep: a label's runs, combined over the sequences (TrackEval fields, fractions)."""

    label: str
    metrics: Mapping[str, float]
    per_sequence: Mapping[str, Mapping[str, float]]
    frames: int
    tracker_seconds: float

    @property
    def tracker_fps(self) -> float:
        return self.frames / self.tracker_seconds if self.tracker_seconds > 0 else float("inf")


def summarise(label: str, results: list[JobResult]) -> Summary:
    """One row from a label's results: one sequence's metrics as they are, several combined (TrackEval's
    COMBINED_SEQ); frames/s is frames over the summed tracker seconds."""
    chosen = [r for r in results if r.label == label]
    if not chosen:
        raise ValueError(f"no results for {label!r}")
    combined = chosen[0].metrics if len(chosen) == 1 else combine_sequences([r.metrics for r in chosen])
    return Summary(
        label,
        combined,
        {r.sequence: r.metrics for r in chosen},
        sum(r.frames for r in chosen),
        sum(r.tracker_seconds for r in chosen),
    )


def percent(value: float) -> str:
    """A score (a fraction) as the sweep tables print it: percent, 3 decimals."""
    return f"{100 * value:.3f}"


# --- searches -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SearchParam:
    """A TrackerConfig field to search: a range [low, high] (numbers) or a list of choices."""

    name: str
    low: float | None = None
    high: float | None = None
    choices: tuple[Any, ...] = ()
    integer: bool = False

    def sample(self, rng: np.random.Generator) -> Any:
        """A random value; floats rounded to 4 decimals, so tables and --set flags stay readable."""
        if self.choices:
            return self.choices[int(rng.integers(len(self.choices)))]
        assert self.low is not None and self.high is not None
        if self.integer:
            return int(rng.integers(int(self.low), int(self.high) + 1))
        return round(float(rng.uniform(self.low, self.high)), 4)

    def grid(self, points: int) -> tuple[Any, ...]:
        """The choices, or `points` evenly spaced values from low to high (distinct integers for ints)."""
        if self.choices:
            return self.choices
        assert self.low is not None and self.high is not None
        values = np.linspace(self.low, self.high, points)
        if self.integer:
            return tuple(int(v) for v in np.unique(np.rint(values)))
        return tuple(round(float(v), 4) for v in values)

    def tune_domain(self) -> Any:
        """The same space as a Ray Tune search domain."""
        from ray import tune

        if self.choices:
            return tune.choice(list(self.choices))
        assert self.low is not None and self.high is not None
        if self.integer:
            return tune.randint(int(self.low), int(self.high) + 1)
        return tune.uniform(self.low, self.high)


def parse_param(text: str, base: TrackerConfig) -> SearchParam:
    """`FIELD=LOW:HIGH` (a number range) or `FIELD=A,B,...` (choices), each value parsed as the field's
    (tracker_flags.parse_value); InputError naming the flag for anything else, or for values the config
    rejects."""
    name, sep, spec = text.partition("=")
    target = config_field(name)
    if not sep or target is None or not target.has_flag:
        known = ", ".join(f.name for f in config_fields() if f.has_flag)
        raise InputError(f"--param {text!r}: expected FIELD=LOW:HIGH or FIELD=A,B with FIELD one of {known}")
    try:
        if ":" in spec:
            if target.kind not in (int, float):
                raise ValueError(f"{target.name} is a {target.kind.__name__} field: list choices, A,B")
            low, high = (parse_value(target, end) for end in spec.split(":", 1))
            if low is None or high is None or not low < high:
                raise ValueError(f"LOW {low} must be below HIGH {high}")
            param = SearchParam(target.name, low=low, high=high, integer=target.kind is int)
            values: tuple[Any, ...] = (low, high)
        else:
            values = tuple(parse_value(target, item) for item in spec.split(","))
            param = SearchParam(target.name, choices=values)
        for value in values:
            base.replace(**{target.name: value})  # the config's own validation of every end point or choice
    except (ValueError, TypeError) as error:
        raise InputError(f"--param {text!r}: {error}") from None
    return param


def search_trials(
    params: list[SearchParam], *, search: SearchKind, samples: int, seed: int, grid_points: int
) -> list[dict[str, Any]]:
    """The trials' parameter values: `samples` seeded random draws, or the full grid (its product)."""
    if len({p.name for p in params}) != len(params):
        raise InputError("--param: each field may be searched once")
    if search == "grid":
        axes = [p.grid(grid_points) for p in params]
        return [
            dict(zip((p.name for p in params), values, strict=True)) for values in itertools.product(*axes)
        ]
    rng = np.random.default_rng(seed)
    return [{p.name: p.sample(rng) for p in params} for _ in range(samples)]


def trial_label(index: int) -> str:
    return f"trial {index + 1}"


def run_search(
    trials: list[dict[str, Any]],
    params: list[SearchParam],
    base: TrackerConfig,
    sequences: list[SequenceSpec],
    perception: PerceptionChoice,
    *,
    benchmark: str | None = None,
    backend: Backend = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> list[Summary]:
    """Each trial's row (base config with the trial's values), in trial order."""
    if backend == "ray":
        return _tune(trials, params, base, sequences, perception, benchmark, workers, address, progress)
    jobs = [
        Job(trial_label(i), spec, base.replace(**values).to_dict(), perception, benchmark)
        for i, values in enumerate(trials)
        for spec in sequences
    ]
    results = run_jobs(jobs, workers=workers, progress=progress, description="trials")
    return [summarise(trial_label(i), results) for i in range(len(trials))]


def tune_trial(
    values: dict[str, Any],
    *,
    base: dict[str, Any],
    sequences: list[SequenceSpec],
    perception: PerceptionChoice,
    benchmark: str | None,
) -> None:
    """Ray Tune's trainable: one trial on every sequence, reported as one result."""
    from ray import tune

    try:
        config = TrackerConfig.from_dict({**base, **values}).to_dict()
        results = [run_job(Job("trial", spec, config, perception, benchmark)) for spec in sequences]
    except InputError as error:
        # Reported, not raised: Tune would log a remote traceback; the driver raises it as one line.
        tune.report({"input_error": str(error)})
        return
    summary = summarise("trial", results)
    tune.report(
        {
            OBJECTIVE: summary.metrics[OBJECTIVE],
            "metrics": dict(summary.metrics),
            "per_sequence": {name: dict(m) for name, m in summary.per_sequence.items()},
            "frames": summary.frames,
            "tracker_seconds": summary.tracker_seconds,
        }
    )


def _tune(
    trials: list[dict[str, Any]],
    params: list[SearchParam],
    base: TrackerConfig,
    sequences: list[SequenceSpec],
    perception: PerceptionChoice,
    benchmark: str | None,
    workers: int | None,
    address: str | None,
    progress: bool,
) -> list[Summary]:
    workers = max(1, workers or os.cpu_count() or 1)
    with (
        ray_session(address, workers),
        progress_bar("trials", len(trials), progress, unit="trials") as advance,
    ):
        from ray import tune
        from ray.tune.search.basic_variant import BasicVariantGenerator

        class Advance(tune.Callback):
            """Moves the progress bar as trials end."""

            def __init__(self, step: Callable[[], None] | None) -> None:
                self.step = step

            def __getstate__(self) -> dict[str, Any]:
                # The Tuner pickles its callbacks (to resume); a progress bar is neither state nor picklable.
                return {"step": None}

            def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
                if self.step is not None:
                    self.step()

            on_trial_error = on_trial_complete

        storage = tempfile.mkdtemp(prefix="grasp-tune-")
        try:
            trainable = tune.with_parameters(
                tune_trial,
                base=base.to_dict(),
                sequences=sequences,
                perception=perception,
                benchmark=benchmark,
            )
            # Tune evaluates exactly the trials drawn here (its search space describes the same ranges),
            # so `--backend ray` and `--backend process` give the same table.
            tuner = tune.Tuner(
                trainable,
                param_space={p.name: p.tune_domain() for p in params},
                tune_config=tune.TuneConfig(
                    metric=OBJECTIVE,
                    mode="max",
                    num_samples=len(trials),
                    search_alg=BasicVariantGenerator(points_to_evaluate=[dict(t) for t in trials]),
                ),
                run_config=tune.RunConfig(
                    storage_path=storage, name="search", verbose=0, callbacks=[Advance(advance)]
                ),
            )
            grid = tuner.fit()
            reported = [(result.config, result.metrics or {}, result.error) for result in grid]
        finally:
            shutil.rmtree(storage, ignore_errors=True)
    return [_trial_summary(i, values, reported) for i, values in enumerate(trials)]


def _trial_summary(index: int, values: dict[str, Any], reported: list[tuple[dict, dict, Any]]) -> Summary:
    """The Tune result of a trial, found by its values (equal values give equal results)."""
    for config, metrics, error in reported:
        if config != values:
            continue
        if "input_error" in metrics:
            raise InputError(metrics["input_error"])
        if error is not None:
            raise error
        return Summary(
            trial_label(index),
            metrics["metrics"],
            metrics["per_sequence"],
            metrics["frames"],
            metrics["tracker_seconds"],
        )
    raise RuntimeError(f"Ray Tune returned no result for {trial_label(index)} {values}")
