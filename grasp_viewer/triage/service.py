"""The two runs `grasp-viewer diff` compares, and what their report shows of them.

`diff SEQ`: the tracker (grasptrack unless the tracker flags say otherwise) runs twice on the same cached
perception (run.service.track), with association iou2d and with voxel, nothing else changed. Each run's
trace is digested per frame (model.RunDigest), evaluated against GT when the sequence has it, recorded,
and the two recordings are joined into one side-by-side recording (<out>/<SEQ>__diff.rrd), which the
HTML report takes its images from.

`diff A.rrd B.rrd`: two recordings written by `grasp-viewer run`, digested from the traces the reader
gives back (the same digest as for a run's own traces), with their recorded ID switches; the report takes
its images from the recordings (light ones have none).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from grasp_viewer.recording.frame_view import RecordedFrames
from grasp_viewer.recording.layout import recording_file
from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.recording.side_by_side import DiffNote, write_side_by_side
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RecordingTarget, RecordMode, RunRequest, track
from grasp_viewer.triage.compare import compare_runs, gt_detections
from grasp_viewer.triage.fragment_causes import explain_diff_fragments
from grasp_viewer.triage.model import DiffReport, RunDigest
from grasp_viewer.triage.switch_causes import explain_switches
from tracker.errors import InputError
from tracker.io.atomic import remove_stale_temporaries, scratch_folder
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.perception.pipeline import Perception

RUN_NAMES = ("iou2d", "voxel")
"""The two runs of `diff SEQ`, named by their association."""


@dataclass(frozen=True)
class ComparedRuns:
    """A diff, with where its report takes images from and the side-by-side recording it wrote."""

    report: DiffReport
    frames: RecordedFrames | None
    """The runs' recordings (None when nothing was recorded)."""
    recording: Path | None = None
    """The side-by-side recording of `diff SEQ` (None for two recordings, or with --record off)."""

    @property
    def linked_recordings(self) -> dict[str, Path]:
        """Run -> the recording the report's event rows open: the side-by-side one of `diff SEQ` (both
        runs in it), or each run's own of `diff A.rrd B.rrd`."""
        if self.recording is not None:
            return dict.fromkeys(self.report.runs, self.recording)
        if self.frames is None:
            return {}
        return {name: rec.path for name, rec in self.frames.recordings.items()}

    @property
    def no_images(self) -> str | None:
        """Why the report has no images, or None."""
        if self.frames is None:
            return "no images: --record off writes no recording to take them from"
        light = [name for name, rec in self.frames.recordings.items() if rec.properties.mode == "light"]
        if light:
            return f"no images: the recording of {', '.join(light)} is light (no images, depth or masks)"
        return None


# --- digests of recordings --------------------------------------------------------------------------
def digest_recording(recording: Recording, name: str) -> RunDigest:
    """A recording as the diff sees a run: the digest of each frame's trace as the recording holds it, and
    its recorded ID switches (None when the run was not evaluated against GT)."""
    digest = RunDigest(name, recording.properties.config, switches=recording.id_switches())
    for frame in recording.frames.tolist():
        trace = recording.trace(frame)
        if trace is not None:
            digest.add(frame, trace)
    return digest


# --- diff SEQ -----------------------------------------------------------------------------------------
def _run_once(
    sequence: Sequence,
    name: str,
    tracker: TrackerChoice,
    perception: Perception,
    choice: PerceptionChoice,
    *,
    mode: RecordMode | None,
    path: Path,
    last_frame: int | None,
    benchmark: str | None,
    progress: bool,
) -> tuple[RunDigest, bool]:
    """One traced run: its digest (with GT switches when the sequence has GT) and whether it was
    interrupted; recorded to `path` unless mode is None."""
    digest = RunDigest(name, tracker.config.to_dict())
    recording = (
        None
        if mode is None
        else RecordingTarget.of(tracker, path, mode, run=name, recording_id=f"{sequence.info.name}-{name}")
    )
    request = RunRequest(
        sequence,
        tracker.config,
        choice,
        last_frame=last_frame,
        benchmark=benchmark,
        recording=recording,
        sinks=(lambda frame, trace: digest.add(frame.index, trace),),
        label=f"{sequence.info.name} {name}",
        progress=progress,
    )
    outcome = track(request, perception)
    if outcome.metrics is not None:
        digest.switches = list(outcome.metrics.id_switches)
        digest.fragmentations = list(outcome.metrics.fragmentations)
    return digest, outcome.interrupted


def one_sequence(spec: str, options: RunOptions) -> Sequence:
    """The one sequence `diff SEQ` names (InputError for a split of several)."""
    sequences = open_sequences(spec, seed=options.seed, frames=options.frames)
    if len(sequences) != 1:
        raise InputError(f"{spec}: holds {len(sequences)} sequences; diff compares runs on one, name it")
    return sequences[0]


def diff_sequence(
    sequence: Sequence,
    tracker: TrackerChoice,
    choice: PerceptionChoice,
    *,
    recording_path: Path,
    mode: RecordMode | None,
    options: RunOptions,
) -> ComparedRuns | None:
    """Both runs, compared, recorded side by side at recording_path unless mode is None (the runs' own
    recordings go to a scratch folder beside it meanwhile); None when Ctrl-C stopped a run (then nothing
    is compared or written)."""
    if "association" in tracker.changes:
        raise InputError("diff runs both associations itself; leave out --association")
    frames, benchmark = options.frames, options.benchmark
    runs = {name: tracker.with_changes(association=name) for name in RUN_NAMES}
    # Perception for the voxel run is a superset (depth and masks); both runs read the same cache.
    perception = build_perception(sequence, choice, runs["voxel"].config)
    remove_stale_temporaries(recording_path.parent)  # a killed diff's scratch folder
    digests: list[RunDigest] = []
    with scratch_folder(recording_path) as scratch:
        paths = {name: scratch / f"{name}.rrd" for name in RUN_NAMES}
        for name, run in runs.items():
            digest, interrupted = _run_once(
                sequence,
                name,
                run,
                perception,
                choice,
                mode=mode,
                path=paths[name],
                last_frame=frames,
                benchmark=benchmark,
                progress=options.progress,
            )
            if interrupted:
                return None
            digests.append(digest)
        objects = None
        if sequence.ground_truth is not None:
            gt = sequence.ground_truth.until(max(digests[0].frames, default=0))
            objects = gt_detections(gt, digests[0].frames, benchmark, sequence.info.name)
        diff = explain_switches(
            compare_runs(*digests, sequence=sequence.info.name, objects=objects), digests, objects
        )
        if objects is not None and sequence.ground_truth is not None:
            diff = explain_diff_fragments(diff, digests, objects, sequence.ground_truth)
        if mode is None:
            return ComparedRuns(diff, None)
        write_side_by_side(
            recording_path,
            paths,
            configs={name: run.config.to_dict() for name, run in runs.items()},
            with_images=mode != "light",
            notes=diff_notes(diff),
            title=f"{sequence.info.name}: {' | '.join(RUN_NAMES)}",
        )
    recordings = {name: open_recording(recording_path, run=name) for name in RUN_NAMES}
    return ComparedRuns(diff, RecordedFrames(recordings), recording_path)


def output_stem(sequence_name: str, tracker: TrackerChoice) -> str:
    """<seq>__diff for the grasptrack preset as it is, else <seq>__<preset>[__<variant>]__diff."""
    run = "" if tracker.run_name == "grasptrack" else f"__{tracker.run_name}"
    return f"{sequence_name}{run}__diff"


def diff_notes(diff: DiffReport) -> list[DiffNote]:
    """The side-by-side recording's difference log: switches only one run makes, divergence streaks."""
    notes = []
    for name, events in diff.only_in.items():
        for e in events:
            other = "no track" if e.other_track_id < 0 else f"track {e.other_track_id}"
            cause = "" if e.cause is None else f"; cause: {e.cause.label}"
            text = (
                f"only in {name}: GT {e.gt_id} track {e.prev_track_id} -> {e.new_track_id} "
                f"({e.stage or '?'}); {e.other_run} gives the detection to {other}{cause}"
            )
            notes.append(DiffNote(e.frame, text, "WARN"))
    for d in diff.divergences:
        tracks = ", ".join(f"{n} track {t}" if t >= 0 else f"{n} none" for n, t in d.track_ids.items())
        notes.append(
            DiffNote(d.first_frame, f"assignments diverge: {tracks} (frames {d.first_frame}-{d.last_frame})")
        )
    return sorted(notes, key=lambda n: n.frame)


# --- diff A.rrd B.rrd ---------------------------------------------------------------------------------
def diff_recordings(first: Path, second: Path) -> ComparedRuns:
    """`diff A.rrd B.rrd`: two recordings of the same perception compared, each digested from its recorded
    traces, with its recorded ID switches."""
    recordings = [open_recording(first), open_recording(second)]
    a, b = (r.properties for r in recordings)
    same = (a.sequence.name, a.sequence.width, a.sequence.height, a.source) == (
        b.sequence.name,
        b.sequence.width,
        b.sequence.height,
        b.source,
    )
    if not same:
        raise InputError(
            f"{first} and {second} record different sequences ({a.sequence.name} from {a.source or '?'}, "
            f"{b.sequence.name} from {b.source or '?'})"
        )
    names = _recording_names(recordings)
    digests = [digest_recording(r, n) for r, n in zip(recordings, names, strict=True)]
    try:
        diff = explain_switches(compare_runs(*digests, sequence=a.sequence.name), digests, None)
    except ValueError as error:
        raise InputError(f"{first} and {second}: {error}") from None
    return ComparedRuns(diff, RecordedFrames(dict(zip(names, recordings, strict=True))))


def _recording_names(recordings: list[Recording]) -> list[str]:
    """The runs' associations where they differ, else the file names (made distinct)."""
    associations = [str(r.properties.config.get("association")) for r in recordings]
    if associations[0] != associations[1]:
        return associations
    stems = [recording_file(r.path).stem for r in recordings]
    return stems if stems[0] != stems[1] else [f"{stems[0]} (A)", f"{stems[1]} (B)"]
