"""`grasp-viewer diff SEQ` and `grasp-viewer diff A.rrd B.rrd`: the ID switches one run makes and the other
does not, and why.

SEQ: the tracker (grasptrack unless the tracker flags say otherwise) runs twice on the same cached
perception, with association iou2d and with voxel, nothing else changed. Each run's trace is digested
per frame (grasp_viewer.diff: cue matrices and decisions, no clouds), evaluated against GT when the
sequence has it, recorded, and the two recordings are joined into one side-by-side recording
(<out>/<SEQ>__diff.rrd); the HTML report (<out>/<SEQ>__diff.html) takes its images from it.

A.rrd B.rrd: two recordings written by `grasp-viewer run`, read back through the reader: their recorded
ID switches (when the run was evaluated against GT), those only in one, and where the recorded
assignments diverge; the report takes its images from the recordings (light ones have none).
"""

from __future__ import annotations

import json
import re
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from grasp_viewer.diff import (
    CUE_LABELS,
    DiffReport,
    FrameDigest,
    RunDigest,
    StageDigest,
    SwitchEvent,
    TrackDigest,
    compare_runs,
    gt_detections,
)
from grasp_viewer.options import TrackerChoice, expand_options
from grasp_viewer.output_files import write_text
from grasp_viewer.providers import PerceptionChoice, build_perception
from grasp_viewer.reader import Recording, open_recording
from grasp_viewer.report import FrameView, write_report
from grasp_viewer.runs import DEFAULT_OUT, RecordingTarget, RecordMode, record_mode, track
from grasp_viewer.side_by_side import DiffNote, write_side_by_side
from tracker.errors import InputError
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences
from tracker.metrics import IdSwitchEvent
from tracker.perception.pipeline import Perception

RUN_NAMES = ("iou2d", "voxel")
"""The two runs of `diff SEQ`, named by their association."""
MAX_TABLE_ROWS = 100
"""Rows per terminal table; the JSON and the report hold everything."""
INTERRUPTED = 130

_PREV_MATCH = re.compile(r"at frame (\d+)$")


# --- images for the report, from recordings ------------------------------------------------------------
class RecordedFrames:
    """The report's FrameSource: each run's frames as its recording holds them."""

    def __init__(self, recordings: dict[str, Recording]) -> None:
        self.recordings = recordings
        self._views: dict[tuple[str, int], FrameView | None] = {}

    def view(self, run: str, frame: int) -> FrameView | None:
        key = (run, frame)
        if key not in self._views:
            self._views[key] = self._read(self.recordings[run], frame)
        return self._views[key]

    @staticmethod
    def _read(recording: Recording, frame: int) -> FrameView | None:
        detections = recording.detections(frame)
        if detections is None:
            return None
        rgb = recording.rgb(frame)
        return FrameView(
            rgb=rgb,
            depth=None if rgb is None else recording.depth(frame),
            masks=None if rgb is None else recording.masks(frame),
            boxes=detections.boxes[:, :4],
            track_ids=detections.track_ids,
            depth_unit=recording.properties.depth_unit,
        )


def _images_note(recordings: dict[str, Recording]) -> str | None:
    """Why the report has no images (light recordings), or None."""
    light = [name for name, rec in recordings.items() if rec.properties.mode != "full"]
    if light:
        return f"no images: the recording of {', '.join(light)} is light (no images, depth or masks)"
    return None


# --- digests of recordings --------------------------------------------------------------------------
def digest_recording(recording: Recording, name: str) -> RunDigest:
    """A recording as the diff sees a run: per-frame detections, stages, decisions and live tracks, and
    its recorded ID switches (None when the run was not evaluated against GT)."""
    births: dict[int, dict[int, int]] = defaultdict(dict)
    for event in recording.events(["birth"]):
        if event.det_index >= 0:
            births[event.frame][event.det_index] = event.track_id
    spans = recording.tracks
    digest = RunDigest(name, recording.properties.config)
    for frame in recording.frames.tolist():
        detections = recording.detections(frame)
        if detections is None:
            continue
        stages = []
        for stage in recording.stages(frame):
            decisions = recording.matches(frame, stage)
            if decisions is None:
                continue
            cues = {}
            for cue in decisions.cues:
                matrix = recording.cost_matrix(frame, stage, cue)
                if matrix is not None:
                    cues[cue] = matrix.values
            stages.append(
                StageDigest(
                    stage, decisions.det_rows, decisions.track_ids, cues, decisions.gate, decisions.matches
                )
            )
        tracks = {}
        for span in spans:
            alive = span.first_frame <= frame <= span.last_frame
            state = recording.track_state(frame, span.track_id) if alive else None
            if state is not None:
                depth = float(state.state[4]) if state.state.shape[0] == 9 else float("nan")
                tracks[span.track_id] = TrackDigest(depth, state.noise_scale, state.occlusion)
        digest.frames[frame] = FrameDigest.build(
            frame,
            detections.boxes,
            detections.depth,
            detections.occlusion,
            detections.occluder,
            stages,
            births.get(frame, {}),
            tracks,
        )
    if recording.logged_property("metrics") is not None:
        digest.switches = [
            IdSwitchEvent(e.frame, e.gt_id, e.prev_track_id, e.track_id, _prev_match_frame(e.detail))
            for e in recording.events(["id_switch"])
        ]
    return digest


def _prev_match_frame(detail: str) -> int:
    """The writer notes an ID switch's last match as '... at frame N'; -1 when it does not."""
    found = _PREV_MATCH.search(detail)
    return int(found.group(1)) if found else -1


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
    outcome = track(
        sequence,
        tracker.config,
        choice,
        last_frame=last_frame,
        benchmark=benchmark,
        recording=recording,
        sinks=(lambda frame, trace: digest.add(frame.index, trace),),
        perception=perception,
        label=f"{sequence.info.name} {name}",
        progress=progress,
    )
    if outcome.metrics is not None:
        digest.switches = list(outcome.metrics.id_switches)
    return digest, outcome.interrupted


def diff_sequence(
    spec: str,
    tracker: TrackerChoice,
    choice: PerceptionChoice,
    *,
    folder: Path,
    mode: RecordMode | None,
    frames: int | None,
    seed: int | None,
    benchmark: str | None,
    progress: bool,
) -> tuple[DiffReport, Path | None, RecordedFrames | None]:
    """Both runs, compared; with the side-by-side recording (None when mode is off) and its frames."""
    if "association" in tracker.changes:
        raise InputError("diff runs both associations itself; leave out --association")
    sequences = open_sequences(spec, seed=seed, frames=frames)
    if len(sequences) != 1:
        raise InputError(f"{spec}: holds {len(sequences)} sequences; diff compares runs on one, name it")
    sequence = sequences[0]
    runs = {name: tracker.with_changes(association=name) for name in RUN_NAMES}
    # Perception for the voxel run is a superset (depth and masks); both runs read the same cache.
    perception = build_perception(sequence, choice, runs["voxel"].config)
    stem = _output_stem(sequence.info.name, tracker)
    folder.mkdir(parents=True, exist_ok=True)
    recording_path = folder / f"{stem}.rrd"
    digests: list[RunDigest] = []
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{stem}.") as scratch:
        paths = {name: Path(scratch) / f"{name}.rrd" for name in RUN_NAMES}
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
                progress=progress,
            )
            if interrupted:
                Console(stderr=True).print("[yellow]interrupted: nothing compared, nothing written[/yellow]")
                raise typer.Exit(INTERRUPTED)
            digests.append(digest)
        objects = None
        if sequence.ground_truth is not None:
            gt = sequence.ground_truth.until(max(digests[0].frames, default=0))
            objects = gt_detections(gt, digests[0].frames, benchmark, sequence.info.name)
        diff = compare_runs(*digests, sequence=sequence.info.name, objects=objects)
        if mode is None:
            return diff, None, None
        write_side_by_side(
            recording_path,
            paths,
            configs={name: run.config.to_dict() for name, run in runs.items()},
            with_images=mode == "full",
            notes=diff_notes(diff),
            title=f"{sequence.info.name}: {' | '.join(RUN_NAMES)}",
        )
    recordings = {name: open_recording(recording_path, run=name) for name in RUN_NAMES}
    return diff, recording_path, RecordedFrames(recordings)


def _output_stem(sequence_name: str, tracker: TrackerChoice) -> str:
    """<seq>__diff for the grasptrack preset as it is, else <seq>__<preset>[__<variant>]__diff."""
    run = "" if tracker.run_name == "grasptrack" else f"__{tracker.run_name}"
    return f"{sequence_name}{run}__diff"


def diff_notes(diff: DiffReport) -> list[DiffNote]:
    """The side-by-side recording's difference log: switches only one run makes, divergence streaks."""
    notes = []
    for name, events in diff.only_in.items():
        for e in events:
            other = "no track" if e.other_track_id < 0 else f"track {e.other_track_id}"
            text = (
                f"only in {name}: GT {e.gt_id} track {e.prev_track_id} -> {e.new_track_id} "
                f"({e.stage or '?'}); {e.other_run} gives the detection to {other}"
            )
            notes.append(DiffNote(e.frame, text, "WARN"))
    for d in diff.divergences:
        tracks = ", ".join(f"{n} track {t}" if t >= 0 else f"{n} none" for n, t in d.track_ids.items())
        notes.append(
            DiffNote(d.first_frame, f"assignments diverge: {tracks} (frames {d.first_frame}-{d.last_frame})")
        )
    return sorted(notes, key=lambda n: n.frame)


# --- diff A.rrd B.rrd ---------------------------------------------------------------------------------
def diff_recordings(first: Path, second: Path) -> tuple[DiffReport, RecordedFrames]:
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
        diff = compare_runs(*digests, sequence=a.sequence.name)
    except ValueError as error:
        raise InputError(f"{first} and {second}: {error}") from None
    return diff, RecordedFrames(dict(zip(names, recordings, strict=True)))


def _recording_names(recordings: list[Recording]) -> list[str]:
    """The runs' associations where they differ, else the file names (made distinct)."""
    associations = [str(r.properties.config.get("association")) for r in recordings]
    if associations[0] != associations[1]:
        return associations
    stems = [r.path.stem for r in recordings]
    return stems if stems[0] != stems[1] else [f"{stems[0]} (A)", f"{stems[1]} (B)"]


# --- the terminal -------------------------------------------------------------------------------------
def _depth(value: float | None) -> str:
    return "–" if value is None or value != value else f"{value:.2f}"


def print_diff(diff: DiffReport, console: Console) -> None:
    names = list(diff.runs)
    summary = Table(title=f"ID switches on {diff.sequence}: {' vs '.join(names)}", title_justify="left")
    for column in ("run", "IDSW", "only in this run", "frames"):
        summary.add_column(column, justify="left" if column == "run" else "right")
    for name, run in diff.runs.items():
        idsw = "no GT" if run.idsw is None else str(run.idsw)
        summary.add_row(name, idsw, str(len(diff.only_in[name])), str(run.frames))
    console.print(summary)
    differing = ", ".join(
        f"{k} ({' / '.join(str(v) for v in vs.values())})" for k, vs in diff.config_differences().items()
    )
    console.print(f"  the runs differ in: {differing or 'nothing'}", markup=False)
    if diff.has_gt:
        for run in diff.runs.values():
            _print_events(console, run.name, run.events)
        _print_only_in(console, diff)
    divergence = (
        f"assignments diverge on {len(diff.divergence_frames)} of {diff.frames_compared} frames, first at "
        f"frame {diff.first_divergence}"
        if diff.divergence_frames
        else "assignments never diverge"
    )
    console.print(f"  {divergence}")
    if not diff.has_gt and diff.divergences:
        table = Table(title="where the assignments diverge (no ground truth)", title_justify="left")
        for column in ("first frame", "last frame", "frames", *(f"{n} track" for n in names)):
            table.add_column(column, justify="right")
        for d in diff.divergences[:MAX_TABLE_ROWS]:
            tracks = [str(d.track_ids[n]) if d.track_ids[n] >= 0 else "none" for n in names]
            table.add_row(str(d.first_frame), str(d.last_frame), str(d.frames), *tracks)
        console.print(table)
        _more(console, len(diff.divergences))


def _print_events(console: Console, name: str, events: tuple[SwitchEvent, ...]) -> None:
    if not events:
        console.print(f"  {name}: no ID switches")
        return
    table = Table(title=f"ID switches of {name}", title_justify="left")
    for column in ("frame", "GT id", "previous track", "new track", "stage", "diverged from", "only here"):
        table.add_column(column, justify="right")
    for e in events[:MAX_TABLE_ROWS]:
        diverged = "–" if e.divergence_frame is None else str(e.divergence_frame)
        only = "yes" if e.only_in_run else ""
        table.add_row(
            str(e.frame), str(e.gt_id), str(e.prev_track_id), str(e.new_track_id), e.stage, diverged, only
        )
    console.print(table)
    _more(console, len(events))


def _print_only_in(console: Console, diff: DiffReport) -> None:
    """One block per event: what happened, then the cues of the pairs that decided it, cue per row, so
    it reads in an 80-column terminal."""
    events = [e for name in diff.runs for e in diff.only_in[name]]
    if not events:
        console.print("  both runs make the same ID switches")
        return
    console.print(f"ID switches only one run makes ({len(events)})", style="bold")
    for e in events[:MAX_TABLE_ROWS]:
        det, occluder = e.detection, e.occluder
        diverged = (
            "never diverged" if e.divergence_frame is None else f"diverged from frame {e.divergence_frame}"
        )
        console.print(
            f"  {e.run}, frame {e.frame}: GT {e.gt_id} went from track {e.prev_track_id} to track "
            f"{e.new_track_id} ({e.stage}); {diverged}",
            markup=False,
        )
        facts = []
        if det is not None:
            facts.append(f"detection {det.row}: depth {_depth(det.depth)}, occlusion {_depth(det.occlusion)}")
        if occluder is not None:
            facts.append(f"occluded by detection {occluder.row} at depth {_depth(occluder.depth)}")
        other = f"track {e.other_track_id} ({e.other_stage})" if e.other_track_id >= 0 else "no track"
        facts.append(f"{e.other_run} gave it {other}")
        console.print("    " + "; ".join(facts), markup=False)
        pairs = [
            (f"new t{e.new_track_id}", e.chosen),
            (f"previous t{e.prev_track_id}", e.previous),
            (f"{e.other_run} t{e.other_track_id}", e.other_chosen),
        ]
        shown = [(label, pair) for label, pair in pairs if pair is not None]
        if not shown:
            continue
        table = Table(box=None, padding=(0, 2), show_edge=False)
        table.add_column("cue", justify="left")
        for label, pair in shown:
            table.add_column(f"{label} ({pair.stage})", justify="right")
        for cue in ("iou2d", "voxel_iou", "direction", "appearance", "total"):
            values = [pair.cues.get(cue) for _, pair in shown]
            table.add_row(CUE_LABELS[cue], *("–" if v is None or v != v else f"{v:.3f}" for v in values))
        console.print(table)
    _more(console, len(events))


def _more(console: Console, count: int) -> None:
    if count > MAX_TABLE_ROWS:
        console.print(f"  ... and {count - MAX_TABLE_ROWS} more (see --json or the report)")


# --- the command --------------------------------------------------------------------------------------
def diff_command(
    targets: Annotated[
        list[str] | None,
        typer.Argument(
            help="A sequence (scenario name, MOT folder or video, as for `run`) to track twice, or two "
            "recordings A.rrd B.rrd to compare. Default: demo.",
            show_default=False,
        ),
    ] = None,
    *,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Folder of the side-by-side recording and the report. Default: recordings/ (for two "
            "recordings: the first one's folder).",
            show_default=False,
        ),
    ] = None,
    record: Annotated[
        str,
        typer.Option(
            "--record",
            help="Side-by-side recording: `full` (with images, which the report shows), `light` or `off`.",
        ),
    ] = "full",
    json_path: Annotated[
        Path | None,
        typer.Option("--json", help="Also write the comparison as JSON to this file.", show_default=False),
    ] = None,
    report_path: Annotated[
        Path | None,
        typer.Option(
            "--report",
            help="HTML failure report. Default: <out>/<SEQ>__diff.html (for two recordings: "
            "<A>__vs__<B>.html).",
            show_default=False,
        ),
    ] = None,
    frames: Annotated[
        int | None,
        typer.Option(
            "--frames", min=1, help="Track only frames 1..N (scenarios are rendered N frames long)."
        ),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", help="Seed of a synthetic scenario. Default: 0.", show_default=False),
    ] = None,
    benchmark: Annotated[
        str | None,
        typer.Option(
            "--benchmark",
            help="Evaluation rules when GT exists: MOT15, MOT16, MOT17, MOT20 or DanceTrack. Default: "
            "inferred from the sequence.",
            show_default=False,
        ),
    ] = None,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show progress bars.")] = True,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Run 2D-IoU and voxel-IoU association on the same perception (or compare two recordings) and list
    the ID switches each makes that the other does not, with the cue values behind each decision."""
    given = targets or ["demo"]
    recordings = [t for t in given if t.lower().endswith(".rrd")]
    console = Console()
    if recordings:
        if len(given) != 2 or len(recordings) != 2:
            raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
        if tracker.variant or tracker.preset_name != "grasptrack":
            raise InputError("tracker flags apply to `diff SEQ`; two recordings are compared as recorded")
        first, second = Path(given[0]), Path(given[1])
        diff, frames_source = diff_recordings(first, second)
        folder = out if out is not None else first.parent
        report = report_path or folder / f"{first.stem}__vs__{second.stem}.html"
        written = None
        no_images = _images_note(frames_source.recordings)
    else:
        if len(given) != 1:
            raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
        mode = record_mode(record)
        folder = out if out is not None else DEFAULT_OUT
        diff, written, frames_source = diff_sequence(
            given[0],
            tracker,
            perception,
            folder=folder,
            mode=mode,
            frames=frames,
            seed=seed,
            benchmark=benchmark,
            progress=progress,
        )
        report = report_path or folder / f"{_output_stem(diff.sequence, tracker)}.html"
        no_images = (
            "no images: --record off writes no recording to take them from"
            if frames_source is None
            else _images_note(frames_source.recordings)
        )
    print_diff(diff, console)
    write_report(report, diff, frames_source, no_images)
    if json_path is not None:
        write_text(json_path, json.dumps(diff.to_json(), indent=1))
    if written is not None:
        console.print(f"  recording {written}", markup=False)
    console.print(f"  report    {report}", markup=False)
    if json_path is not None:
        console.print(f"  json      {json_path}", markup=False)


def register(app: typer.Typer) -> None:
    app.command("diff")(expand_options(diff_command))
