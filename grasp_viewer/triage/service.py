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

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from grasp_viewer.recording.frame_view import RecordedFrames
from grasp_viewer.recording.layout import recording_file
from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.recording.side_by_side import DiffNote, write_side_by_side
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.output_names import inputs_label
from grasp_viewer.run.providers import build_perception, perception_config
from grasp_viewer.run.service import RecordingTarget, RecordMode, RunRequest, SequenceSpec, track
from grasp_viewer.triage.compare import compare_runs, gt_detections
from grasp_viewer.triage.fragment_causes import explain_diff_fragments
from grasp_viewer.triage.model import DiffReport, RunDigest
from grasp_viewer.triage.runs import runs_stem
from grasp_viewer.triage.switch_causes import explain_switches
from tracker.errors import InputError, InputWarning
from tracker.io.atomic import remove_stale_temporaries, scratch_folder
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.perception.pipeline import Perception
from tracker.trace import CUE_LABELS, GEOMETRIC_CUES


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
        digest.matches, digest.present = outcome.metrics.matches, outcome.metrics.present
    return digest, outcome.interrupted


def one_sequence(spec: str, options: RunOptions) -> Sequence:
    """The one sequence `diff SEQ` names (InputError for a split of several)."""
    sequences = open_sequences(spec, seed=options.seed, frames=options.frames)
    if len(sequences) != 1:
        raise InputError(f"{spec}: holds {len(sequences)} sequences; diff compares runs on one, name it")
    return sequences[0]


def diff_sequence(
    sequence: Sequence,
    runs: Mapping[str, TrackerChoice],
    choice: PerceptionChoice,
    *,
    recording_path: Path,
    mode: RecordMode | None,
    options: RunOptions,
) -> ComparedRuns | None:
    """The runs (triage.runs.parse_runs), compared, recorded side by side at recording_path unless mode is
    None (the runs' own recordings go to a scratch folder beside it meanwhile); None when Ctrl-C stopped
    a run (then nothing is compared or written)."""
    frames, benchmark = options.frames, options.benchmark
    # One perception holding what every run needs; all runs read the same cache.
    perception = build_perception(sequence, choice, perception_config([r.config for r in runs.values()]))
    remove_stale_temporaries(recording_path.parent)  # a killed diff's scratch folder
    digests: list[RunDigest] = []
    with scratch_folder(recording_path) as scratch:
        paths = {name: scratch / f"{name}.rrd" for name in runs}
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
            compare_runs(digests, sequence=sequence.info.name, objects=objects), digests, objects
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
            title=f"{sequence.info.name}: {' | '.join(runs)}",
        )
    recordings = {name: open_recording(recording_path, run=name) for name in runs}
    return ComparedRuns(diff, RecordedFrames(recordings), recording_path)


def output_stem(
    sequence: Sequence,
    tracker: TrackerChoice,
    choice: PerceptionChoice,
    frames: int | None,
    runs: Iterable[str],
) -> str:
    """<seq>__diff for the grasptrack preset as it is on the default perception over every frame and the
    default runs, else <seq>[__<preset>[__<variant>]][__<inputs>]__diff[__<run>_vs_<run>...]
    (output_names.inputs_label, triage.runs.runs_stem)."""
    run = "" if tracker.run_name == "grasptrack" else f"__{tracker.run_name}"
    seed = SequenceSpec.of(sequence, frames).seed
    inputs = inputs_label(choice, frames, () if seed is None else (seed,))
    return f"{sequence.info.name}{run}{f'__{inputs}' if inputs else ''}__diff{runs_stem(list(runs))}"


def diff_notes(diff: DiffReport) -> list[DiffNote]:
    """The side-by-side recording's difference log: every run's ID switches, each with its cause and what
    the other geometric cues would have done (warnings where only that run makes it), and the divergence
    streaks."""
    notes = []
    for name, run in diff.runs.items():
        for e in run.events:
            other = "no track" if e.other_track_id < 0 else f"track {e.other_track_id}"
            where = f"only in {name}" if e.only_in_run else f"in {name} and another run"
            cause = "" if e.cause is None else f"; cause: {e.cause.label}"
            verdicts = ", ".join(
                f"{CUE_LABELS[cue]} {e.counterfactual.get(cue, 'unknown')}" for cue in GEOMETRIC_CUES
            )
            text = (
                f"{where}: GT {e.gt_id} track {e.prev_track_id} -> {e.new_track_id} ({e.stage or '?'}); "
                f"{e.other_run} gives the detection to {other}{cause}; with another cue: {verdicts}"
            )
            notes.append(DiffNote(e.frame, text, "WARN" if e.only_in_run else "INFO"))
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
    _warn_other_frames(first, second, recordings)
    digests = [digest_recording(r, n) for r, n in zip(recordings, names, strict=True)]
    try:
        diff = explain_switches(compare_runs(digests, sequence=a.sequence.name), digests, None)
    except ValueError as error:
        raise InputError(f"{first} and {second}: {error}") from None
    return ComparedRuns(diff, RecordedFrames(dict(zip(names, recordings, strict=True))))


def _warn_other_frames(first: Path, second: Path, recordings: list[Recording]) -> None:
    """One InputWarning when the recordings hold different frames: only those both hold are compared, and
    each run's recorded ID switches are its whole run's."""
    a, b = (set(r.frames.tolist()) for r in recordings)
    if a == b:
        return

    def span(frames: set[int]) -> str:
        return f"{len(frames)} frames ({min(frames)}..{max(frames)})" if frames else "no frames"

    warnings.warn(
        f"{first} holds {span(a)}, {second} {span(b)}: only the {len(a & b)} frames both hold are compared",
        InputWarning,
        stacklevel=3,
    )


def _recording_names(recordings: list[Recording]) -> list[str]:
    """The runs' associations where they differ, else the file names (made distinct)."""
    associations = [str(r.properties.config.get("association")) for r in recordings]
    if associations[0] != associations[1]:
        return associations
    stems = [recording_file(r.path).stem for r in recordings]
    return stems if stems[0] != stems[1] else [f"{stems[0]} (A)", f"{stems[1]} (B)"]
