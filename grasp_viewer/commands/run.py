"""`grasp-viewer run SEQ`: perception (cached) + tracker over one or more sequences, with a recording."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.flags.options import expand_options
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.console import print_metrics, print_outcome
from grasp_viewer.run.service import RunRequest, record_mode, track
from grasp_viewer.support.interrupts import INTERRUPTED
from tracker.io.sources import open_sequences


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
            help="Recording: `compact` (images, depth, masks, clouds and all tracker internals, sized for "
            "the viewer: masks at most 960 px wide, clouds of at most 1,000 points a track for display), "
            "`full` (every mask pixel and cloud point), `light` (no images, no clouds) or `off`.",
        ),
    ] = "compact",
    no_record: Annotated[bool, typer.Option("--no-record", help="Same as --record off.")] = False,
    options: RunOptions,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Track a sequence, write MOT results and a Rerun recording, print metrics when GT exists."""
    mode = record_mode("off" if no_record else record)
    outcomes = []
    for sequence in open_sequences(seq, seed=options.seed, frames=options.frames):
        request = RunRequest(
            sequence,
            tracker.config,
            perception,
            last_frame=options.frames,
            benchmark=options.benchmark,
            label=sequence.info.name,
            progress=options.progress,
        )
        outcome = track(request.with_outputs(tracker, out, mode))
        print_outcome(outcome)
        outcomes.append(outcome)
        if outcome.interrupted:
            break  # Ctrl-C stops the whole command, not only this sequence
    print_metrics(outcomes, title=f"{tracker.run_name} on {seq}")
    if outcomes and outcomes[-1].interrupted:
        raise typer.Exit(INTERRUPTED)


def register(app: typer.Typer) -> None:
    app.command("run")(expand_options(run))
