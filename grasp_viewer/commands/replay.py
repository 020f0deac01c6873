"""`grasp-viewer replay REC.rrd`: a recording, headless: summary, one frame's decisions, results, re-run."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from grasp_viewer.flags.options import ShowProgress, expand_options
from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.run.choices import PerceptionChoice, TrackerChoice
from grasp_viewer.run.console import print_metrics, print_outcome
from grasp_viewer.run.service import RunRequest, SequenceSpec, record_mode, track
from grasp_viewer.support.consoles import make_console
from grasp_viewer.support.interrupts import INTERRUPTED
from grasp_viewer.support.output_files import write_text
from grasp_viewer.triage.service import digest_recording
from grasp_viewer.triage.switch_causes import explain_run
from tracker.decisions import decisions
from tracker.errors import InputError
from tracker.io.mot import format_results
from tracker.io.outputs import check_apart, check_output
from tracker.trace import (
    DETECTION_TIER_DROPPED,
    DETECTION_TIER_HIGH,
    DETECTION_TIER_LOW,
    FrameTrace,
    StageTrace,
)

console = make_console()
PERCENT_FIELDS = ("HOTA", "DetA", "AssA", "MOTA", "IDF1")
STAGE_TITLES = {"high": "stage 1 (high scores)", "low": "stage 2 (BYTE, low scores)", "ocr": "stage 3 (OCR)"}
SUMMARY_FIELDS = (
    "association",
    "appearance",
    "danc",
    "docm",
    "use_byte",
    "projection",
    "voxel_size",
    "occlusion_alpha",
    "det_thresh",
    "iou_threshold",
)
"""The config fields the summary names: the paper's switches and the two thresholds (the recording
holds all of them; test_cli_replay checks these are TrackerConfig fields)."""
TIER_NAMES = {DETECTION_TIER_HIGH: "high", DETECTION_TIER_LOW: "low", DETECTION_TIER_DROPPED: "dropped"}


def replay(
    recording: Annotated[Path, typer.Argument(help="A recording written by `grasp-viewer run` (.rrd).")],
    *,
    frame: Annotated[
        int | None,
        typer.Option("--frame", help="Print this frame's detections, cost matrices and decisions as tables."),
    ] = None,
    export: Annotated[
        Path | None,
        typer.Option("--export", help="Write the MOT results read back from the recording to this file."),
    ] = None,
    rerun_tracker: Annotated[
        bool,
        typer.Option(
            "--rerun-tracker",
            help="Re-run the tracker (settings from the tracker flags below) on the perception cached for "
            "this recording, and write a new recording.",
        ),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output folder of --rerun-tracker, as for `run`. Default: recordings/"),
    ] = None,
    record: Annotated[
        str | None,
        typer.Option(
            "--record",
            help="Recording mode of --rerun-tracker: compact, full, light or off. Default: the recording's "
            "own mode.",
        ),
    ] = None,
    run: Annotated[
        str | None,
        typer.Option(
            "--run",
            help="Of a side-by-side recording (`diff`), the run to replay (iou2d, voxel). Without it the "
            "summary and --frame show every run; --export and --rerun-tracker need one.",
            show_default=False,
        ),
    ] = None,
    progress: ShowProgress = True,
    tracker: TrackerChoice,
) -> None:
    """Summarise a recording; with options, one frame's decisions, the results, or a re-run."""
    if export is not None:
        check_apart({"--export": export}, {recording: "the recording"})
        check_output(export)  # before anything is read or re-run
    first = open_recording(recording, run=run)
    runs = (
        [first]
        if run is not None or len(first.runs) < 2
        else [open_recording(recording, run=n) for n in first.runs]
    )
    if len(runs) > 1 and (export is not None or rerun_tracker):
        raise InputError(
            f"{recording}: holds the runs {', '.join(first.runs)} side by side; choose one with --run"
        )
    for rec in runs:
        if len(runs) > 1:
            console.print(Text(f"run {rec.run}", style="bold underline"))
        if frame is not None:
            print_frame(rec, frame)
        if frame is None and export is None and not rerun_tracker:
            print_summary(rec)
    if export is not None:
        write_text(export, format_results((r.frame, r.track_id, r.box) for r in first.results()))
        console.print(f"results read back from the recording: {export}")
    if rerun_tracker:
        rerun(first, tracker, out=out, mode=record or first.properties.mode, progress=progress)


def print_summary(rec: Recording) -> None:
    """What the recording holds: its run, sequence, frames, tracks, events and metrics."""
    props = rec.properties
    info = props.sequence
    run = props.run
    if rec.notice:
        console.print(Text(rec.notice, style="yellow"))
    frames = rec.frames
    span = f"{frames[0]}..{frames[-1]}" if frames.size else "none"
    console.print(Text(f"{rec.path}", style="bold"))
    console.print(
        f"  sequence  {info.name} ({props.source}), {info.width}x{info.height}, {info.length} frames "
        f"at {info.frame_rate:g} fps"
    )
    console.print(
        f"  run       {run.get('run', '?')} (preset {run.get('preset', '?')}), {props.mode} recording, "
        f"depth unit {props.depth_unit}, status {props.status}"
    )
    console.print(f"  frames    {frames.size} recorded ({span})")
    tracks = rec.tracks
    console.print(f"  tracks    {len(tracks)}")
    events = rec.events()
    counts = Counter(e.kind for e in events)
    console.print("  events    " + (", ".join(f"{n} {kind}" for kind, n in sorted(counts.items())) or "none"))
    config = props.config
    console.print("  config    " + ", ".join(f"{k}={config[k]}" for k in SUMMARY_FIELDS if k in config))
    if tracks:
        table = Table(title="tracks", title_justify="left")
        for column in ("track", "first frame", "last frame", "frames alive"):
            table.add_column(column, justify="right")
        for span_ in tracks:
            table.add_row(
                str(span_.track_id),
                str(span_.first_frame),
                str(span_.last_frame),
                str(span_.last_frame - span_.first_frame + 1),
            )
        console.print(table)
    id_switches = [e for e in events if e.kind == "id_switch"]
    if id_switches:
        causes = {
            (e.frame, e.gt_id): e.cause
            for e in explain_run(digest_recording(rec, rec.run or "run"))
            if e.cause is not None
        }
        table = Table(title="identity switches against ground truth", title_justify="left")
        for column in ("event", "frame", "GT id", "previous track", "new track"):
            table.add_column(column, justify="right")
        table.add_column("cause", justify="left")
        for number, event in enumerate(id_switches, start=1):
            cause = causes.get((event.frame, event.gt_id))
            table.add_row(
                str(number),
                str(event.frame),
                str(event.gt_id),
                str(event.prev_track_id),
                str(event.track_id),
                "?" if cause is None else f"{cause.label} ({cause.detail})" if cause.detail else cause.label,
            )
        console.print(table)
    metrics = rec.logged_property("metrics")
    if metrics is not None:
        table = Table(title="metrics (TrackEval definitions)", title_justify="left")
        for name in (*PERCENT_FIELDS, "IDSW"):
            table.add_column(name, justify="right")
        table.add_row(*[f"{100 * metrics[n]:.3f}" for n in PERCENT_FIELDS], str(metrics["IDSW"]))
        console.print(table)
    elif not rec.path.name.endswith(".partial"):
        console.print("  metrics   none recorded (the sequence has no ground truth)")


def print_frame(rec: Recording, frame: int) -> None:
    """One frame's stages: each cue matrix with detection rows and track ids, the gate and the decisions."""
    frames = rec.frames
    if frame not in frames:
        span = f"{frames[0]}..{frames[-1]}" if frames.size else "none"
        raise InputError(f"{rec.path}: frame {frame} is not in the recording (frames {span})")
    trace = rec.trace(frame)
    if trace is not None:
        print_detections(frame, trace)
        for stage in trace.stages:
            print_stage(stage)
    events = [e for e in rec.events() if e.frame == frame]
    for event in events:
        what = (
            f"GT {event.gt_id}: track {event.prev_track_id} -> {event.track_id}"
            if event.kind == "id_switch"
            else f"track {event.track_id}"
            + (f" (detection {event.det_index})" if event.det_index >= 0 else "")
        )
        console.print(f"  event {event.kind}: {what}" + (f" - {event.detail}" if event.detail else ""))


def print_detections(frame: int, trace: FrameTrace) -> None:
    """One frame's detections: box, score, tier, depth, occlusion, and the track and stage that took each."""
    detections, taken = trace.detections, decisions(trace).track_ids
    table = Table(title=f"frame {frame}: detections", title_justify="left")
    for column in ("row", "x1", "y1", "x2", "y2", "score", "tier", "depth", "occlusion", "occluder", "track"):
        table.add_column(column, justify="right")
    for row, box in enumerate(detections.boxes):
        table.add_row(
            str(row),
            *[f"{v:.1f}" for v in box[:4]],
            f"{box[4]:.3f}",
            TIER_NAMES.get(int(detections.tier[row]), "?"),
            f"{detections.depth[row]:.2f}",
            f"{detections.occlusion[row]:.2f}",
            str(int(detections.occluder[row])) if detections.occluder[row] >= 0 else "-",
            str(int(taken[row])) if taken[row] >= 0 else "-",
        )
    console.print(table)


def print_stage(stage: StageTrace) -> None:
    """The stage's decisions in a line, then each cue matrix with the matched and gated pairs marked."""
    matched = {(int(d), int(t)) for d, t in stage.matches}
    rejected = {(int(d), int(t)) for d, t in stage.rejected}
    how = "one-hit shortcut" if stage.shortcut else "solver"
    console.print(
        Text(
            f"{STAGE_TITLES.get(stage.name, stage.name)}: {len(matched)} matched, {len(rejected)} gated "
            f"({how}; gate on {stage.geometric_cue})",
            style="bold",
        )
    )
    for cue, values in stage.cues.items():
        if values.size:
            console.print(cue_table(stage, cue, matched, rejected))


def cue_table(
    stage: StageTrace, cue: str, matched: set[tuple[int, int]], rejected: set[tuple[int, int]]
) -> Table:
    """Rows = detections, columns = tracks; matched pairs bold green, gated pairs red."""
    values = stage.cues[cue]
    table = Table(title=f"{stage.name} / {cue}  (rows: detection, columns: track)", title_justify="left")
    table.add_column("det", justify="right")
    for track_id in stage.track_ids:
        table.add_column(f"t{track_id}", justify="right")
    for r, det in enumerate(stage.det_rows):
        cells = []
        for c, track_id in enumerate(stage.track_ids):
            pair = (int(det), int(track_id))
            style = "bold green" if pair in matched else ("red" if pair in rejected else "")
            cells.append(Text(f"{values[r, c]:.3f}", style=style))
        table.add_row(str(det), *cells)
    return table


def rerun(rec: Recording, tracker: TrackerChoice, *, out: Path | None, mode: str, progress: bool) -> None:
    """Track the recorded sequence again with other tracker settings, on the perception cached for the
    recording."""
    record = record_mode(mode)
    run = rec.properties.run
    spec, flags = run.get("sequence_spec"), run.get("perception_flags")
    if spec is None or flags is None:
        raise InputError(
            f"{rec.path}: the recording does not say how to rebuild its inputs (written by an "
            "older grasp-viewer); run `grasp-viewer run` again instead"
        )
    sequence_spec = SequenceSpec.from_json(spec)
    # The cache as the recorded run left it: read it, whatever that run was told about recomputing.
    choice = dataclasses.replace(PerceptionChoice.from_json(flags), recompute=False, no_cache=False)
    sequence = sequence_spec.open()
    request = RunRequest(
        sequence,
        tracker.config,
        choice,
        last_frame=sequence_spec.frames,
        label=sequence.info.name,
        progress=progress,
    )
    request = request.with_outputs(tracker, out, record)
    recorded = request.recording.path if request.recording is not None else None
    check_apart(
        {"the results file": request.results_path, "the recording": recorded},
        {rec.path: "the replayed recording"},
    )
    outcome = track(request)
    print_outcome(outcome)
    print_metrics(
        [outcome], title=f"{tracker.run_name} on {sequence_spec.source} (re-run of {rec.path.name})"
    )
    if outcome.interrupted:
        raise typer.Exit(INTERRUPTED)


def register(app: typer.Typer) -> None:
    app.command("replay")(expand_options(replay))
