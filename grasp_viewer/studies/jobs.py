"""A sweep's unit of work and its rows: a Job is one tracker run (one sequence, one config) as plain
picklable data: the sequence as a spec to re-open (source, seed, frames), the config as a dict, the
perception flags. Perception is computed once per sequence in the calling process (prepare_perception)
before the jobs fan out (backends.py), so workers only read the detections, depth, masks and embeddings
from the cache. (The answers to the tracker's own box prompts depend on the config; workers add them to
the prompt cache, whose chunks are replaced atomically: two workers racing on a chunk at worst recompute
an answer.) A Summary is a row: a label's runs combined over the sequences.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.inputs import run_inputs
from grasp_viewer.run.providers import build_perception, perception_config
from grasp_viewer.run.service import RunRequest, SequenceSpec, track
from grasp_viewer.support.progress import progress_bar
from tracker.cloud_stats import CloudStats
from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.io.outputs import check_apart, check_output
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.metrics import SequenceMetrics, combine_sequences
from tracker.perception.cache import default_cache_root
from tracker.stage_counts import StageCounts, add_counts

OBJECTIVE = "HOTA"
"""What searches maximise."""
SCORES = ("HOTA", "AssA", "IDF1")
"""The scores a sweep's tables, CSV and plots show for each row or trial (in percent)."""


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


def check_sweep_outputs(
    outputs: Mapping[str, Path | None],
    sequences: list[tuple[SequenceSpec, Sequence]],
    choice: PerceptionChoice,
) -> None:
    """A sweep's tables and plots (what names each -> path), checked before its runs: none replaces an input
    of a run, and each can be written (InputError in one line)."""
    for _, sequence in sequences:
        check_apart(outputs, run_inputs(sequence, choice))
    for path in outputs.values():
        if path is not None:
            check_output(path)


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
    """What a worker sends back of one job: its metrics, frames and tracker seconds, and how its stages
    went and its clouds were (for the studies' columns: OCR matches, saturated voxel IoU)."""

    label: str
    sequence: str
    metrics: SequenceMetrics
    frames: int
    tracker_seconds: float
    stages: dict[str, StageCounts] = field(default_factory=dict)
    clouds: CloudStats | None = None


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
        job.label,
        sequence.info.name,
        outcome.metrics,
        outcome.frames_done,
        outcome.tracker_seconds,
        outcome.stages,
        outcome.clouds,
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
@dataclass(frozen=True)
class Summary:
    """A row of a sweep: a label's runs, combined over the sequences (TrackEval fields, fractions)."""

    label: str
    metrics: Mapping[str, float]
    per_sequence: Mapping[str, Mapping[str, float]]
    frames: int
    tracker_seconds: float
    stages: Mapping[str, StageCounts] = field(default_factory=dict)
    """Each stage's pair counts over the row's runs."""
    clouds: CloudStats | None = None
    """The row's cloud figures over its runs (None without clouds)."""

    @property
    def saturated_share(self) -> float:
        """Share of stage-1 overlapping pairs at voxel IoU exactly 1 (NaN without clouds or pairs)."""
        if self.clouds is None or self.clouds.pairs == 0:
            return math.nan
        return self.clouds.pairs_one / self.clouds.pairs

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
    stages: dict[str, StageCounts] = {}
    for result in chosen:
        stages = add_counts(stages, result.stages)
    clouds = [r.clouds for r in chosen if r.clouds is not None]
    return Summary(
        label,
        combined,
        {r.sequence: r.metrics for r in chosen},
        sum(r.frames for r in chosen),
        sum(r.tracker_seconds for r in chosen),
        stages,
        functools.reduce(operator.add, clouds) if clouds else None,
    )


def percent(value: float) -> str:
    """A score (a fraction) as the sweep tables print it: percent, 3 decimals."""
    return f"{100 * value:.3f}"


# --- searches -------------------------------------------------------------------------------------------
