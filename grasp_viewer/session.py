"""One tracker run over one sequence: perception -> tracker -> sinks, with a progress bar.

Shared by `run`, `diff`, `replay --rerun-tracker` and `ablate`. The results file is written atomically
at the end, also after Ctrl-C (with the frames done), and the frame sinks (the recording) are closed
whatever happens, so an interrupted run leaves outputs that open.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.frame import FrameResult
from tracker.grasptrack import GraspTracker
from tracker.io.mot import TrackResults, format_results, write_atomic
from tracker.io.sequence import Sequence
from tracker.perception.pipeline import PerceivedFrame, Perception

FrameSink = Callable[[PerceivedFrame, FrameResult], None]

stderr = Console(stderr=True)


@dataclass
class RunOutcome:
    sequence: Sequence
    config: TrackerConfig
    results: TrackResults
    frames_done: int
    interrupted: bool
    tracker_seconds: float
    total_seconds: float
    results_path: Path | None
    perception_seconds: dict[str, float] = field(default_factory=dict)
    perception_cached: dict[str, int] = field(default_factory=dict)
    metrics: Any = None
    """tracker.metrics.SequenceMetrics when the sequence has ground truth and the run was evaluated."""

    @property
    def tracker_fps(self) -> float:
        return self.frames_done / self.tracker_seconds if self.tracker_seconds > 0 else float("inf")


@contextlib.contextmanager
def progress_bar(description: str, total: int, enabled: bool = True) -> Iterator[Callable[[], None]]:
    """A rich progress bar on stderr; yields a function that advances it by one frame."""
    if not enabled:
        yield lambda: None
        return
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("frames"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=stderr, transient=False) as progress:
        task = progress.add_task(description, total=total)
        yield lambda: progress.advance(task)


def run_sequence(
    sequence: Sequence,
    config: TrackerConfig,
    perception: Perception,
    *,
    results_path: Path | None,
    trace: bool = False,
    sinks: tuple[FrameSink, ...] = (),
    label: str = "",
    show_progress: bool = True,
    last_frame: int | None = None,
) -> RunOutcome:
    """Track every frame of a sequence (1..length, frames without detections included)."""
    tracker = GraspTracker(config, trace=trace)
    rows: list[tuple[int, int, np.ndarray, float]] = []
    frames_done = 0
    tracker_seconds = 0.0
    interrupted = False
    started = time.perf_counter()
    length = sequence.info.length if last_frame is None else min(last_frame, sequence.info.length)
    try:
        frames = perception.frames(sequence, last=length)
        # closing(): on Ctrl-C the generator's cleanup runs now, saving the perception computed so far.
        with (
            progress_bar(label or sequence.info.name, length, show_progress) as advance,
            contextlib.closing(frames),
        ):
            for frame in frames:
                inputs = frame.inputs()
                prompts = perception.stats["prompts"].seconds
                tick = time.perf_counter()
                try:
                    result = tracker.update(inputs)
                except ValueError as error:
                    if isinstance(error, InputError):
                        raise
                    raise InputError(f"{sequence.source}: frame {frame.index}: {error}") from None
                # The segmenter answering the tracker's prompts is perception, not tracking.
                tracker_seconds += (
                    time.perf_counter() - tick - (perception.stats["prompts"].seconds - prompts)
                )
                # A frame counts as done once tracked, before the sinks: Ctrl-C while it is being recorded
                # still leaves results and frame count in agreement.
                frames_done += 1
                rows.extend((frame.index, int(r[4]), r[:4].copy(), float(r[5])) for r in result.tracks)
                for sink in sinks:
                    sink(frame, result)
                advance()
    except KeyboardInterrupt:
        interrupted = True
        stderr.print(f"[yellow]interrupted after {frames_done} frames; keeping what was done[/yellow]")
    results = _as_results(rows)
    if results_path is not None:
        write_atomic(results_path, format_results((f, i, box) for f, i, box, _ in rows))
    return RunOutcome(
        sequence=sequence,
        config=config,
        results=results,
        frames_done=frames_done,
        interrupted=interrupted,
        tracker_seconds=tracker_seconds,
        total_seconds=time.perf_counter() - started,
        results_path=results_path,
        perception_seconds={k: v.seconds for k, v in perception.stats.items()},
        perception_cached={k: v.cached for k, v in perception.stats.items()},
    )


def _as_results(rows: list[tuple[int, int, np.ndarray, float]]) -> TrackResults:
    boxes = np.array([box for _, _, box, _ in rows], dtype=np.float64).reshape(-1, 4)
    xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)
    return TrackResults(
        frames=np.array([f for f, _, _, _ in rows], dtype=np.int64),
        ids=np.array([i for _, i, _, _ in rows], dtype=np.int64),
        boxes=xywh,
        scores=np.array([s for _, _, _, s in rows], dtype=np.float64),
    )
