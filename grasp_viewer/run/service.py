"""A run: one sequence through perception, the tracker and its sinks, evaluated against ground truth.

The application service behind `run`, `replay --rerun-tracker`, `diff SEQ`, `ablate` and `tune`:
`track()` checks that its outputs can be written and claims them against other runs, checks the ground
truth, builds the perception (or takes the caller's), runs the tracker over the frames
(`run_sequence`), hands every frame's trace to the sinks (the recording, a diff's digest), writes the
MOT results file and evaluates the run when the sequence has ground truth. Whatever would make a run
fail at its end (an output that cannot be written, another run writing the same output, ground truth
that cannot be evaluated) fails it before the first frame, in one line.

Ctrl-C: a frame goes into the results and into the sinks with SIGINT held (interrupts.py), so an
interrupt lands between frames; the results file is then written atomically with the frames done, and
the recording is closed with the same frames (RecordingWriter is a context manager), so an interrupted
run leaves outputs that open and agree.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from grasp_viewer.run.choices import PerceptionChoice, TrackerChoice
from grasp_viewer.run.inputs import run_inputs
from grasp_viewer.run.output_names import run_label
from grasp_viewer.run.providers import build_perception
from grasp_viewer.support.interrupts import held_interrupts
from grasp_viewer.support.progress import note_if_slow, progress_bar, stderr
from tracker.cloud_stats import CloudStats
from tracker.compiled import load_kernels
from tracker.config import TrackerConfig
from tracker.depth_units import DepthUnit
from tracker.errors import InputError
from tracker.grasptrack import GraspTracker
from tracker.io.atomic import remove_stale_temporaries
from tracker.io.mot import TrackResults, format_results, write_atomic
from tracker.io.outputs import check_apart, reserve_outputs
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.perception.intrinsics import FovCamera
from tracker.perception.pipeline import PerceivedFrame, Perception
from tracker.stage_counts import StageCounts, add_counts
from tracker.timing import RunTimings
from tracker.trace import FrameTrace

if TYPE_CHECKING:
    from grasp_viewer.recording.writer import RecordingWriter
    from tracker.metrics import SequenceMetrics

FrameSink = Callable[[PerceivedFrame, FrameTrace], None]
"""Called with every tracked frame and its trace (a run with sinks is traced)."""

RecordMode = Literal["compact", "full", "light"]
RECORD_MODES = ("compact", "full", "light", "off")
DEFAULT_OUT = Path("recordings")


def record_mode(text: str) -> RecordMode | None:
    """The --record flag: compact, full or light, None for off; InputError for anything else."""
    if text not in RECORD_MODES:
        raise InputError(f"--record must be one of {', '.join(RECORD_MODES)}; got {text!r}")
    modes: dict[str, RecordMode] = {"compact": "compact", "full": "full", "light": "light"}
    return modes.get(text)


@dataclass(frozen=True)
class SequenceSpec:
    """What re-opens exactly one sequence in any process or later run: open_sequences(source, seed,
    frames). Recordings keep it (as JSON) so that `replay --rerun-tracker` rebuilds their inputs."""

    source: str
    seed: int | None = None
    frames: int | None = None
    """Frames 1..frames were tracked (None: all); a scenario is rendered that long."""

    @classmethod
    def of(cls, sequence: Sequence, frames: int | None) -> SequenceSpec:
        seed = sequence.seed if isinstance(sequence, SyntheticSequence) else None
        return cls(sequence.source, seed, frames)

    def open(self) -> Sequence:
        (sequence,) = open_sequences(self.source, seed=self.seed, frames=self.frames)
        return sequence

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.source, "seed": self.seed, "frames": self.frames}

    @classmethod
    def from_json(cls, values: Mapping[str, Any]) -> SequenceSpec:
        return cls(values["spec"], values.get("seed"), values.get("frames"))


@dataclass
class RunOutcome:
    """What a run did: its results, how many frames it tracked and whether Ctrl-C stopped it, its metrics when
    the sequence has ground truth, where its outputs went, and the figures its summary prints (seconds, cache
    use, clouds, the voxel edge, timings). The commands print it and the sweeps keep its metrics."""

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
    metrics: SequenceMetrics | None = None
    """TrackEval-identical metrics when the sequence has ground truth and the run was evaluated."""
    recording_path: Path | None = None
    clouds: CloudStats | None = None
    """Empty-cloud counts summed over the frames (None when the decisions used no clouds)."""
    stages: dict[str, StageCounts] = field(default_factory=dict)
    """Each stage's pairs, box candidates, pairs past the gate and matches, summed over the frames."""
    voxel_sizes: tuple[float, ...] = ()
    """The voxel edge of each tracked frame, in depth_unit (empty when the decisions used no clouds)."""
    depth_unit: DepthUnit | None = None
    camera_note: str = ""
    """One line about an assumed camera (a field of view nobody gave), empty when it was given."""
    timings: RunTimings | None = None
    """Seconds per perception component, tracker stage and the sinks."""

    @property
    def tracker_fps(self) -> float:
        return self.frames_done / self.tracker_seconds if self.tracker_seconds > 0 else float("inf")


@dataclass(frozen=True)
class RecordingTarget:
    """Where and how a run is recorded, and the names its properties give the run."""

    path: Path
    mode: RecordMode
    preset: str
    variant: str
    run: str
    recording_id: str | None = None
    """Rerun's recording id (default: the file stem)."""

    @classmethod
    def of(
        cls,
        tracker: TrackerChoice,
        path: Path,
        mode: RecordMode,
        run: str | None = None,
        recording_id: str | None = None,
    ) -> RecordingTarget:
        """run: the run's name (default: the tracker's, <preset>[__<variant>])."""
        return cls(path, mode, tracker.preset_name, tracker.variant, run or tracker.run_name, recording_id)


def output_paths(sequence: Sequence, label: str, out: Path | None) -> tuple[Path, Path]:
    """(results file, recording): with --out, DIR/<seq>.txt (TrackEval's layout) and DIR/<seq>__<label>.rrd;
    without, both in recordings/ named <seq>__<label>, the label saying what made the run
    (output_names.run_label), so that runs do not overwrite each other."""
    name = sequence.info.name
    folder = DEFAULT_OUT if out is None else out
    results = folder / (f"{name}.txt" if out is not None else f"{name}__{label}.txt")
    return results, folder / f"{name}__{label}.rrd"


@dataclass(frozen=True)
class RunRequest:
    """Everything one run is asked to do, handed whole from the command to the tracker loop: which
    sequence, tracker config and perception, over which frames, evaluated by which rules, into which
    outputs and sinks."""

    sequence: Sequence
    config: TrackerConfig
    perception: PerceptionChoice
    """The perception flags (the providers are built from them unless the caller passes its own)."""
    last_frame: int | None = None
    """Track frames 1..last_frame (None: all)."""
    benchmark: str | None = None
    """Evaluation rules where there is ground truth (None: inferred from the sequence)."""
    results_path: Path | None = None
    """Where the MOT results file goes (None: not written)."""
    recording: RecordingTarget | None = None
    """Where and how the run is recorded (None: not recorded)."""
    sinks: tuple[FrameSink, ...] = ()
    """Called with every tracked frame and its trace (a diff's digest); a run with sinks is traced."""
    label: str = ""
    """The progress bar's name (default: the sequence's)."""
    progress: bool = True
    unpaired_recording: Path | None = None
    """A run without a recording: the recording its results file's name pairs with, removed once the
    results are written (an earlier run's, which they would no longer match)."""

    def with_outputs(self, tracker: TrackerChoice, out: Path | None, mode: RecordMode | None) -> RunRequest:
        """The request with `grasp-viewer run`'s outputs (output_paths): the results file, and the
        recording unless mode is None (then that name's earlier recording is removed)."""
        seed = SequenceSpec.of(self.sequence, self.last_frame).seed
        label = run_label(tracker.run_name, self.perception, self.last_frame, seed)
        results_path, recording_path = output_paths(self.sequence, label, out)
        recording = None if mode is None else RecordingTarget.of(tracker, recording_path, mode)
        unpaired = recording_path if mode is None else None
        return dataclasses.replace(
            self, results_path=results_path, recording=recording, unpaired_recording=unpaired
        )


def track(request: RunRequest, perception: Perception | None = None) -> RunOutcome:
    """One run over frames 1..last_frame, recorded and evaluated; see the module docstring.

    perception: the providers to use (default: built from the request's choice for its config; diff
    shares one between its two runs).
    """
    sequence = request.sequence
    outputs = (request.results_path, None if request.recording is None else request.recording.path)
    check_apart(
        dict(zip(("the results file", "the recording"), outputs, strict=True)),
        run_inputs(sequence, request.perception),
    )
    with reserve_outputs(*outputs):
        for folder in {path.parent for path in outputs if path is not None}:
            remove_stale_temporaries(folder)  # what a killed run left behind
        if perception is None:
            # First: a scenario's ground truth is then read from the perception cache.
            perception = build_perception(sequence, request.perception, request.config)
        started = time.perf_counter()
        reading = (
            "rendering the ground truth (every frame; the perception cache keeps it unless --no-cache)"
            if isinstance(sequence, SyntheticSequence)
            else "reading the ground truth"
        )
        with note_if_slow(f"{sequence.info.name}: {reading}", enabled=request.progress):
            check_ground_truth_of(sequence, request.benchmark)
        ground_truth_seconds = time.perf_counter() - started
        outcome = _track(request, perception)
        if outcome.timings is not None:
            # Before the kernels, as it happened.
            start_up = {"ground truth": ground_truth_seconds, **outcome.timings.start_up}
            outcome.timings.start_up = start_up
        return outcome


def _track(request: RunRequest, perception: Perception) -> RunOutcome:
    """track() once its outputs are claimed."""
    note = camera_note(request.sequence, perception)

    def tracked(sinks: tuple[FrameSink, ...]) -> RunOutcome:
        outcome = run_sequence(dataclasses.replace(request, sinks=sinks), perception)
        outcome.metrics = evaluate(outcome, request.benchmark)
        outcome.camera_note = note
        return outcome

    recording = request.recording
    if recording is None:
        return tracked(request.sinks)
    with _open_writer(request, perception) as writer:
        images = _ImageSeconds()
        outcome = tracked((*request.sinks, _recording_sink(writer, recording.mode, images)))
        if outcome.timings is not None:
            outcome.timings.sink_images = images.seconds
        if outcome.metrics is not None:
            writer.log_id_switches(outcome.metrics.id_switches)
            writer.log_property("metrics", dict(outcome.metrics))
        if outcome.clouds is not None:
            writer.log_property("clouds", outcome.clouds.summary())
        writer.log_property("stages", {name: asdict(c) for name, c in outcome.stages.items()})
        if outcome.interrupted:
            # run_sequence caught the Ctrl-C and kept the frames done, so the block ends normally.
            writer.close(status="interrupted")
    outcome.recording_path = recording.path
    return outcome


def _open_writer(request: RunRequest, perception: Perception) -> RecordingWriter:
    # Imported here: only runs that record need the Rerun SDK (sweep workers never load it).
    from grasp_viewer.recording.writer import RecordingWriter

    target, sequence = request.recording, request.sequence
    assert target is not None
    return RecordingWriter(
        target.path,
        sequence=sequence.info,
        config=request.config.to_dict(),
        camera=perception.camera_for(sequence),
        mode=target.mode,
        source=sequence.source,
        depth_unit=perception.depth.unit if perception.depth is not None else "m",
        recording_id=target.recording_id,
        properties={
            "preset": target.preset,
            "variant": target.variant,
            "run": target.run,
            "perception": perception.describe(),
            # What `replay --rerun-tracker` needs to rebuild this run's inputs from the cache.
            "perception_flags": request.perception.to_json(),
            "sequence_spec": SequenceSpec.of(sequence, request.last_frame).to_json(),
            "camera_note": camera_note(sequence, perception),
        },
    )


@dataclass
class _ImageSeconds:
    """Seconds a recording sink spent reading (or rendering) the frames' images it logs."""

    seconds: float = 0.0


def _recording_sink(writer: RecordingWriter, mode: RecordMode, images: _ImageSeconds) -> FrameSink:
    full = mode != "light"  # compact and full record the images

    def record(frame: PerceivedFrame, trace: FrameTrace) -> None:
        image = None
        if full:
            started = time.perf_counter()
            image = frame.context.image
            images.seconds += time.perf_counter() - started
        writer.log_frame(
            frame.index,
            trace,
            image=image,
            depth=frame.depth if full else None,
            masks=frame.masks if full else None,
        )

    return record


def run_sequence(request: RunRequest, perception: Perception) -> RunOutcome:
    """Track every frame of the request's sequence (1..length, frames without detections included),
    traced when it has sinks, which get each frame's trace; writes the results file if it names one."""
    sequence, config, sinks = request.sequence, request.config, request.sinks
    results_path, last_frame, show_progress = request.results_path, request.last_frame, request.progress
    tracker = GraspTracker(config, trace=bool(sinks))
    rows: list[tuple[int, int, np.ndarray, float]] = []
    clouds: CloudStats | None = None
    stages: dict[str, StageCounts] = {}
    voxel_sizes: list[float] = []
    frames_done = 0
    tracker_seconds = 0.0
    sink_seconds = 0.0
    interrupted = False
    started = time.perf_counter()
    length = sequence.info.length if last_frame is None else min(last_frame, sequence.info.length)
    unit: DepthUnit | None = perception.depth.unit if perception.depth is not None else None
    start_up: dict[str, float] = {}
    if config.needs_depth or config.needs_masks or (sinks and unit is not None):
        # Once per process, before the first frame: otherwise it would be counted as that frame's.
        with note_if_slow(
            "compiling the tracker's kernels (numba; once per installation, several seconds)",
            enabled=show_progress,
        ):
            start_up["kernels"] = load_kernels()
    try:
        frames = perception.frames(sequence, last=length)
        # closing(): on Ctrl-C the generator's cleanup runs now, saving the perception computed so far.
        with (
            progress_bar(request.label or sequence.info.name, length, show_progress) as advance,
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
                # The frame goes into the results and every sink, or (Ctrl-C before it was tracked) into
                # none: a Ctrl-C meanwhile is raised once the frame is in all of them.
                with held_interrupts():
                    frames_done += 1
                    rows.extend((frame.index, int(r[4]), r[:4].copy(), float(r[5])) for r in result.tracks)
                    if result.clouds is not None:
                        clouds = result.clouds if clouds is None else clouds + result.clouds
                    stages = add_counts(stages, result.stages)
                    if result.voxel_size is not None:
                        voxel_sizes.append(result.voxel_size)
                    if result.trace is not None:
                        tick = time.perf_counter()
                        for sink in sinks:
                            sink(frame, result.trace)
                        sink_seconds += time.perf_counter() - tick
                advance()
    except KeyboardInterrupt:
        interrupted = True
        stderr.print(f"[yellow]{_interrupted_note(frames_done, results_path)}[/yellow]")
    results = _as_results(rows)
    # A run stopped before its first frame leaves the results file as it was: an empty one says nothing.
    if results_path is not None and (frames_done or not interrupted):
        with held_interrupts():  # a second Ctrl-C waits for the results to be written
            write_atomic(results_path, format_results((f, i, box) for f, i, box, _ in rows))
            _remove_unpaired(request.unpaired_recording)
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
        clouds=clouds,
        stages=stages,
        voxel_sizes=tuple(voxel_sizes),
        depth_unit=unit,
        timings=RunTimings.of(perception.seconds(), tracker.stage_times.seconds, sink_seconds, start_up),
    )


def _interrupted_note(frames_done: int, results_path: Path | None) -> str:
    """What an interrupted run says it keeps: nothing before its first frame, the frames done in the
    results file when it writes one (a diff or a sweep decides itself what it keeps)."""
    if results_path is None:
        return f"interrupted after {frames_done} frames"
    if frames_done == 0:
        return "interrupted before the first frame; no results written"
    return f"interrupted after {frames_done} frames; keeping what was done in {results_path}"


def _remove_unpaired(recording: Path | None) -> None:
    """Remove an earlier run's recording beside results that no longer match it, and say so."""
    if recording is None or not recording.is_file():
        return
    try:
        recording.unlink()
    except OSError as error:
        raise InputError(
            f"{recording}: cannot remove this earlier run's recording ({error.strerror})"
        ) from None
    stderr.print(
        f"removed {recording}: an earlier run's recording, which the new results beside it would not match "
        "(this run records nothing)",
        markup=False,
        highlight=False,
    )


def camera_note(sequence: Sequence, perception: Perception) -> str:
    """One line when the camera is a field of view nobody gave (`--camera auto` found no intrinsics)
    and something uses it (clouds, or a depth prior's focal length); empty otherwise."""
    camera = perception.camera_source
    if not isinstance(camera, FovCamera) or not camera.assumed or perception.depth is None:
        return ""
    k = camera.camera(sequence.info)
    return (
        f"{sequence.info.name}: no camera intrinsics known; assuming a {camera.horizontal_fov_deg:g} degree "
        f"horizontal field of view (fx = fy = {k.fx:.1f} px, principal point at the image centre); "
        "set --fov, --intrinsics FX,FY,CX,CY or --camera-file"
    )


def check_ground_truth_of(sequence: Sequence, benchmark: str | None) -> None:
    """InputError (file and line) for ground truth that evaluating the run would refuse, so that it is
    refused before the run tracks, not after."""
    from tracker.metrics import check_ground_truth

    if sequence.ground_truth is not None:
        check_ground_truth(sequence.ground_truth, sequence.info, benchmark)


def evaluate(outcome: RunOutcome, benchmark: str | None) -> SequenceMetrics | None:
    """TrackEval-identical metrics of a run when its sequence has ground truth (None otherwise); a run
    that stopped early is evaluated on the frames it tracked."""
    from tracker.metrics import evaluate_sequence

    gt = outcome.sequence.ground_truth
    if gt is None or outcome.frames_done == 0:
        return None
    info = outcome.sequence.info
    done = outcome.frames_done
    if done < info.length:
        info = dataclasses.replace(info, length=done)
        gt = gt.until(done)
    return evaluate_sequence(gt, outcome.results, info, benchmark)


def _as_results(rows: list[tuple[int, int, np.ndarray, float]]) -> TrackResults:
    boxes = np.array([box for _, _, box, _ in rows], dtype=np.float64).reshape(-1, 4)
    xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)
    return TrackResults(
        frames=np.array([f for f, _, _, _ in rows], dtype=np.int64),
        ids=np.array([i for _, i, _, _ in rows], dtype=np.int64),
        boxes=xywh,
        scores=np.array([s for _, _, _, s in rows], dtype=np.float64),
    )
