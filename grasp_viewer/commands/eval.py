"""`grasp-viewer eval`: TrackEval-identical HOTA, CLEAR, Identity and Count for a folder of results files.

Where the files are follows TrackEval (tracker.metrics.folders): the sequences come from the ground truth
(`ROOT/<SEQ>/gt/gt.txt` with `ROOT/<SEQ>/seqinfo.ini`) or from a `--seqmap`; the results are
`DIR/<SEQ>.txt`, or `DIR/data/<SEQ>.txt` when DIR is a TrackEval tracker folder. Other files there
(TrackEval's own pedestrian_summary.txt, a stray file) are ignored, and ground-truth sequences without a
results file left out; both are named on stderr. Everything is read and evaluated before anything is
written, so bad input leaves no JSON behind.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.support.consoles import make_console
from grasp_viewer.support.output_files import write_text
from tracker.io.outputs import check_apart, check_output
from tracker.metrics import COMBINED, Benchmark, evaluate_layout, evaluation_layout, metrics_table

_BENCHMARK_HELP = (
    "Preprocessing rules of this benchmark (distractor classes, zero-marked rows). "
    "Default: inferred per sequence: MOT16/MOT17/MOT20/DanceTrack from the sequence name's prefix, "
    "MOT15 when gt.txt has no class column (-1), else MOT17."
)


def eval_command(
    gt: Annotated[
        Path,
        typer.Option(
            "--gt",
            help="Ground-truth root holding <SEQ>/seqinfo.ini and <SEQ>/gt/gt.txt; its sequences are the "
            "ones evaluated (unless --seqmap names them).",
        ),
    ],
    results: Annotated[
        Path,
        typer.Option(
            "--results",
            help="Folder of MOT results files <SEQ>.txt, or a TrackEval tracker folder (results in its "
            "data/). Other files are ignored and named.",
        ),
    ],
    seqmap: Annotated[
        Path | None,
        typer.Option(
            "--seqmap",
            help="TrackEval seqmap file (a header line, then one sequence name per line): evaluate these "
            "sequences, in this order; each needs its results file. Default: every ground-truth sequence "
            "with a results file.",
            show_default=False,
        ),
    ] = None,
    benchmark: Annotated[
        Benchmark | None, typer.Option("--benchmark", help=_BENCHMARK_HELP, show_default=False)
    ] = None,
    json_path: Annotated[
        Path | None,
        typer.Option(
            "--json",
            help="Also write every TrackEval field (fractions) per sequence and COMBINED_SEQ to this JSON "
            "file (written atomically). Default: no JSON.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Evaluate results files against MOTChallenge ground truth: HOTA, DetA, AssA, MOTA, IDF1, IDSW."""
    layout = evaluation_layout(gt, results, seqmap)
    if json_path is not None:
        read = layout.inputs() if seqmap is None else {**layout.inputs(), seqmap: "the --seqmap file"}
        check_apart({"--json": json_path}, read)
        check_output(json_path)
    started = time.perf_counter()
    evaluated = evaluate_layout(layout, benchmark)
    elapsed = time.perf_counter() - started

    console = make_console()
    per_sequence = evaluated.per_sequence
    title = f"{layout.results_folder} ({evaluated.benchmark.value} rules)"
    console.print(metrics_table(per_sequence, evaluated.combined, title=title))
    frames = sum(metrics["CLR_Frames"] for metrics in per_sequence.values())
    console.print(f"evaluated {len(per_sequence)} sequence(s), {frames} frames, in {elapsed:.3f} s")
    for note in layout.notes():
        typer.echo(f"note: {note}", err=True)
    if json_path is not None:
        payload = {
            name: dict(metrics) for name, metrics in {**per_sequence, COMBINED: evaluated.combined}.items()
        }
        write_text(json_path, json.dumps(payload, indent=2) + "\n")


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_command)
