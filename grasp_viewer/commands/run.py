"""`grasp-viewer run SEQ`: perception (cached) + tracker over one or more sequences, with a recording."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer
from rich.console import Console

from grasp_viewer.options import TrackerChoice, expand_options
from grasp_viewer.providers import PerceptionChoice, build_perception
from grasp_viewer.session import RunOutcome, run_sequence
from tracker.errors import InputError
from tracker.io.sequence import Sequence
from tracker.io.sources import open_sequences

DEFAULT_OUT = Path("recordings")
RECORD_MODES = ("full", "light", "off")
console = Console()

if TYPE_CHECKING:
    from tracker.metrics import SequenceMetrics


def output_paths(sequence: Sequence, run_name: str, out: Path | None) -> tuple[Path, Path]:
    """(results file, recording): with --out, DIR/<seq>.txt (TrackEval's layout) and DIR/<seq>__<run>.rrd;
    without, both in recordings/ named <seq>__<run> so that runs do not overwrite each other."""
    name = sequence.info.name
    folder = DEFAULT_OUT if out is None else out
    results = folder / (f"{name}.txt" if out is not None else f"{name}__{run_name}.txt")
    return results, folder / f"{name}__{run_name}.rrd"


def run(
    seq: Annotated[
        str,
        typer.Argument(
            help="What to track: a synthetic scenario name (`demo`, see `grasp-viewer scenarios list`), a "
            "MOTChallenge sequence folder, a folder of sequences (a benchmark split), or a video file."
        ),
    ] = "demo",
    *,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Output folder. With it: DIR/<SEQ>.txt (MOT results, TrackEval layout) and "
            "DIR/<SEQ>__<run>.rrd. (default: recordings/, results named <SEQ>__<run>.txt)",
        ),
    ] = None,
    record: Annotated[
        str,
        typer.Option(
            "--record",
            help="Recording: `full` (images, depth, masks, clouds and all tracker internals), `light` (no "
            "images, no clouds) or `off`.",
        ),
    ] = "full",
    no_record: Annotated[bool, typer.Option("--no-record", help="Same as --record off.")] = False,
    frames: Annotated[
        int | None,
        typer.Option(
            "--frames", min=1, help="Track only frames 1..N (scenarios are rendered N frames long)."
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of a synthetic scenario. (default: 0)")
    ] = None,
    benchmark: Annotated[
        str | None,
        typer.Option(
            "--benchmark",
            help="Evaluation rules when GT exists: MOT15, MOT16, MOT17, MOT20 or "
            "DanceTrack. (default: inferred from the sequence)",
        ),
    ] = None,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show progress bars.")] = True,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Track a sequence, write MOT results and a Rerun recording, print metrics when GT exists."""
    mode = "off" if no_record else record
    if mode not in RECORD_MODES:
        raise InputError(f"--record must be one of {', '.join(RECORD_MODES)}; got {record!r}")
    sequences = open_sequences(seq, seed=seed, frames=frames)
    outcomes = [
        track_one(
            sequence,
            tracker,
            perception,
            out=out,
            mode=mode,
            last_frame=frames,  # type: ignore[arg-type]
            benchmark=benchmark,
            progress=progress,
        )
        for sequence in sequences
    ]
    report_metrics(outcomes, title=f"{tracker.run_name} on {seq}")


def track_one(
    sequence: Sequence,
    tracker: TrackerChoice,
    choice: PerceptionChoice,
    *,
    out: Path | None,
    mode: Literal["full", "light", "off"],
    last_frame: int | None,
    benchmark: str | None,
    progress: bool,
) -> RunOutcome:
    """One sequence: run, write results and recording, log ID switches against GT into the recording."""
    from grasp_viewer.recording import RecordingWriter

    config = tracker.config
    perception = build_perception(sequence, choice, config)
    results_path, recording_path = output_paths(sequence, tracker.run_name, out)
    if mode == "off":
        outcome = run_sequence(
            sequence,
            config,
            perception,
            results_path=results_path,
            label=sequence.info.name,
            show_progress=progress,
            last_frame=last_frame,
        )
        outcome.metrics = evaluate(outcome, benchmark)
        print_outcome(outcome, None)
        return outcome
    description = perception.describe()
    camera = perception.camera_for(sequence)
    depth_unit = perception.depth.unit if perception.depth is not None else "m"
    writer = RecordingWriter(
        recording_path,
        sequence=sequence.info,
        config=config.to_dict(),
        camera=camera,
        mode=mode,
        source=sequence.source,
        depth_unit=depth_unit,
        properties={
            "preset": tracker.preset_name,
            "variant": tracker.variant,
            "run": tracker.run_name,
            "perception": description,
            # What `replay --rerun-tracker` needs to rebuild this run's inputs from the cache.
            "perception_flags": perception_flags(choice),
            "sequence_spec": sequence_spec(sequence, last_frame),
        },
    )
    full = mode == "full"

    def log(frame, result) -> None:  # type: ignore[no-untyped-def]
        writer.log_frame(
            frame.index,
            result.trace,
            image=frame.context.image if full else None,
            depth=frame.depth if full else None,
            masks=frame.masks if full else None,
        )

    try:
        outcome = run_sequence(
            sequence,
            config,
            perception,
            results_path=results_path,
            trace=True,
            sinks=(log,),
            label=sequence.info.name,
            show_progress=progress,
            last_frame=last_frame,
        )
        outcome.metrics = evaluate(outcome, benchmark)
        if outcome.metrics is not None:
            writer.log_id_switches(outcome.metrics.id_switches)
            writer.log_property("metrics", dict(outcome.metrics))
    except BaseException as error:
        writer.close(status="failed", detail=f"{type(error).__name__}: {error}")
        raise
    writer.close(status="interrupted" if outcome.interrupted else "complete")
    print_outcome(outcome, recording_path)
    return outcome


def perception_flags(choice: PerceptionChoice) -> dict[str, Any]:
    """The perception flags as JSON values (paths as strings), so a recording can name its inputs."""
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(choice).items()}


def sequence_spec(sequence: Sequence, last_frame: int | None) -> dict[str, Any]:
    """How to open this sequence again: its source, a scenario's seed, the frames tracked."""
    return {"spec": sequence.source, "seed": getattr(sequence, "seed", None), "frames": last_frame}


def evaluate(outcome: RunOutcome, benchmark: str | None) -> SequenceMetrics | None:
    """TrackEval-identical metrics of a run when its sequence has ground truth (None otherwise); a run
    that stopped early is evaluated on the frames it tracked."""
    from tracker.metrics import evaluate_sequence

    gt = outcome.sequence.ground_truth
    if gt is None or outcome.frames_done == 0:
        return None
    info = outcome.sequence.info
    # Ctrl-C can land between counting a frame and keeping its rows; the rows decide the length then.
    done = max(outcome.frames_done, int(outcome.results.frames.max(initial=0)))
    if done < info.length:
        info = dataclasses.replace(info, length=done)
        gt = gt.until(done)
    return evaluate_sequence(gt, outcome.results, info, benchmark)


def print_outcome(outcome: RunOutcome, recording: Path | None) -> None:
    cached = {k: v for k, v in outcome.perception_cached.items() if v}
    computed = {k: s for k, s in outcome.perception_seconds.items() if s > 0}
    perception = ", ".join(f"{k} {s:.1f} s" for k, s in computed.items()) or "nothing computed"
    if cached:
        # Prompts are counted per box (the tracker prompts several boxes a frame), the rest per frame.
        unit = {"prompts": "boxes"}
        counts = ", ".join(f"{k} {n} {unit.get(k, 'frames')}" for k, n in cached.items())
        perception += f" (cached: {counts})"
    state = "interrupted after" if outcome.interrupted else "tracked"
    name, seconds = outcome.sequence.info.name, outcome.total_seconds
    console.print(
        f"{name}: {state} {outcome.frames_done} frames in {seconds:.1f} s "
        f"(tracker {outcome.tracker_fps:.0f} frames/s); perception: {perception}"
    )
    if outcome.results_path is not None:
        console.print(f"  results   {outcome.results_path}")
    if recording is not None:
        console.print(f"  recording {recording}")


def report_metrics(outcomes: list[RunOutcome], title: str) -> None:
    from tracker.metrics import metrics_table

    per_sequence = {o.sequence.info.name: o.metrics for o in outcomes if o.metrics is not None}
    if per_sequence:
        console.print(metrics_table(per_sequence, title=title))


def register(app: typer.Typer) -> None:
    app.command("run")(expand_options(run))
