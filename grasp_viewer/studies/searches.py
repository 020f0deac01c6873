"""Parameter searches (`tune`): the trials drawn here, seeded (random) or as a grid, and evaluated on the
process pool or through Ray Tune (the same trials as points_to_evaluate), HOTA the objective."""

from __future__ import annotations

import itertools
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.config_fields import config_field, config_fields, parse_value
from grasp_viewer.run.service import SequenceSpec
from grasp_viewer.studies.backends import (
    Backend,
    ray_session,
    run_jobs,
)
from grasp_viewer.studies.jobs import OBJECTIVE, Job, Summary, run_job, summarise
from grasp_viewer.support.progress import progress_bar
from tracker.config import TrackerConfig
from tracker.errors import InputError

SearchKind = Literal["random", "grid"]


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
    (run.config_fields.parse_value); InputError naming the flag for anything else, or for values the config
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
    """The name of the index-th trial (trial 001, ...)."""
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
