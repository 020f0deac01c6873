"""`grasp-viewer eval`: TrackEval-identical HOTA, CLEAR, Identity and Count for a folder of results files.

The sequences are the results files present (`DIR/<SEQ>.txt`); each needs `ROOT/<SEQ>/seqinfo.ini` and
`ROOT/<SEQ>/gt/gt.txt`. GT sequences without a results file are named on stderr and left out, as
TrackEval leaves out sequences that are not in its sequence list. Everything is read and evaluated before
anything is written, so bad input leaves no JSON behind.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from grasp_viewer.output_files import write_text
from tracker.errors import InputError
from tracker.io.mot import (
    GroundTruth,
    SequenceInfo,
    TrackResults,
    read_ground_truth,
    read_results,
    read_seqinfo,
)
from tracker.metrics import (
    COMBINED,
    Benchmark,
    combine_sequences,
    evaluate_sequence,
    infer_benchmark,
    metrics_table,
)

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
            help="Ground-truth root holding <SEQ>/seqinfo.ini and <SEQ>/gt/gt.txt.",
        ),
    ],
    results: Annotated[
        Path,
        typer.Option(
            "--results",
            help="Folder of MOT results files <SEQ>.txt, the sequences to evaluate.",
        ),
    ],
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
    sequences, without_results = _sequences(gt, results)
    started = time.perf_counter()
    inputs = {name: _read(gt / name, results_file) for name, results_file in sequences.items()}
    benchmarks = {name: benchmark or infer_benchmark(name, truth) for name, (truth, _, _) in inputs.items()}
    if len(set(benchmarks.values())) > 1:
        listed = ", ".join(f"{name}: {b.value}" for name, b in benchmarks.items())
        raise InputError(f"sequences look like different benchmarks ({listed}); choose one with --benchmark")
    per_sequence = {
        name: evaluate_sequence(truth, tracked, info, benchmarks[name])
        for name, (truth, tracked, info) in inputs.items()
    }
    combined = combine_sequences(list(per_sequence.values()))
    elapsed = time.perf_counter() - started

    console = Console()
    used = next(iter(benchmarks.values()))
    console.print(metrics_table(per_sequence, combined, title=f"{results} ({used.value} rules)"))
    frames = sum(metrics["CLR_Frames"] for metrics in per_sequence.values())
    console.print(f"evaluated {len(per_sequence)} sequence(s), {frames} frames, in {elapsed:.3f} s")
    if without_results:
        typer.echo(f"note: not evaluated, no results file: {', '.join(without_results)}", err=True)
    if json_path is not None:
        payload = {name: dict(metrics) for name, metrics in {**per_sequence, COMBINED: combined}.items()}
        write_text(json_path, json.dumps(payload, indent=2) + "\n")


def _sequences(gt_root: Path, results_dir: Path) -> tuple[dict[str, Path], list[str]]:
    """Sequence name -> results file (sorted), and the GT sequences that have no results file;
    InputError for a results file without ground truth."""
    if not gt_root.is_dir():
        raise InputError(f"{gt_root}: ground-truth root is not a folder")
    if not results_dir.is_dir():
        raise InputError(f"{results_dir}: results folder is not a folder")
    known = sorted(p.parent.parent.name for p in gt_root.glob("*/gt/gt.txt"))
    files = sorted(p for p in results_dir.glob("*.txt") if not p.name.startswith("."))
    if not files:
        raise InputError(f"{results_dir}: no results files (<SEQ>.txt)")
    for path in files:
        if path.stem not in known:
            raise InputError(
                f"{path}: unknown sequence {path.stem!r}: no {gt_root / path.stem / 'gt' / 'gt.txt'} "
                f"(ground truth has: {', '.join(known) or 'nothing'})"
            )
    without_results = [name for name in known if name not in {p.stem for p in files}]
    return {path.stem: path for path in files}, without_results


def _read(sequence_dir: Path, results_file: Path) -> tuple[GroundTruth, TrackResults, SequenceInfo]:
    return (
        read_ground_truth(sequence_dir / "gt" / "gt.txt"),
        read_results(results_file),
        read_seqinfo(sequence_dir / "seqinfo.ini"),
    )


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_command)
