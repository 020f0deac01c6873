"""Evaluating a folder of results against a ground-truth root, as TrackEval does: where the files are
(evaluation_layout: which sequences, which results files, which files are not results), then every
metric per sequence and combined (evaluate_layout).

The sequences come from the ground truth: every `GT/<SEQ>/gt/gt.txt` (with `GT/<SEQ>/seqinfo.ini`), or
the names in a seqmap file (TrackEval's `seqmaps/<BENCHMARK>-<split>.txt`: a header line, then one name
per line). Results are `<SEQ>.txt` in the results folder, or in its `data/` when it is a TrackEval
tracker folder (`trackers/<split>/<tracker>/data/<SEQ>.txt`, beside TrackEval's own outputs). Anything
else there (`pedestrian_summary.txt`, `pedestrian_detailed.csv`, a stray file) is ignored and listed,
as TrackEval ignores it; hidden files are skipped without a word. A sequence of the ground truth without
results is left out and listed; one named by a seqmap is required, as TrackEval requires it.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from tracker.errors import InputError
from tracker.io.mot import (
    GroundTruth,
    SequenceInfo,
    TrackResults,
    read_ground_truth,
    read_results,
    read_seqinfo,
    read_text,
)
from tracker.io.names import check_sequence_name
from tracker.metrics.combine import combine_sequences
from tracker.metrics.evaluate import SequenceMetrics, evaluate_sequence
from tracker.metrics.preprocess import Benchmark, infer_benchmark, parse_benchmark

TRACKER_SUB_FOLDER = "data"
"""TrackEval's TRACKER_SUB_FOLDER: where a tracker folder keeps its results files."""


@dataclass(frozen=True)
class SequenceFiles:
    """The files of one sequence to evaluate."""

    name: str
    folder: Path
    """GT/<SEQ>: holds seqinfo.ini and gt/gt.txt."""
    results: Path

    def read(self) -> tuple[GroundTruth, TrackResults, SequenceInfo]:
        """Ground truth, results and seqinfo, each checked as it is read (InputError naming file and line)."""
        return (
            read_ground_truth(self.folder / "gt" / "gt.txt"),
            read_results(self.results),
            read_seqinfo(self.folder / "seqinfo.ini"),
        )


@dataclass(frozen=True)
class EvaluationLayout:
    sequences: tuple[SequenceFiles, ...]
    """The sequences to evaluate, in sequence-list order (sorted by name without a seqmap)."""
    results_folder: Path
    """Where the results files were found: the folder given, or its data/."""
    without_results: tuple[str, ...]
    """Ground-truth sequences that have no results file (only without a seqmap)."""
    ignored: tuple[Path, ...]
    """Entries of the results folder (and of a tracker folder around data/) that are not results files."""

    def inputs(self) -> dict[Path, str]:
        """Every file evaluating this layout reads -> what it is (no output may replace one)."""
        read: dict[Path, str] = {}
        for files in self.sequences:
            read[files.results] = f"the results of {files.name}"
            read[files.folder / "gt" / "gt.txt"] = f"the ground truth of {files.name}"
            read[files.folder / "seqinfo.ini"] = f"the seqinfo.ini of {files.name}"
        return read

    def notes(self) -> list[str]:
        """One line each about what was left out, for the CLI to print."""
        notes = []
        if self.ignored:
            names = ", ".join(p.name + ("/" if p.is_dir() else "") for p in self.ignored)
            notes.append(f"ignored, not results of a ground-truth sequence: {names}")
        if self.without_results:
            notes.append(f"not evaluated, no results file: {', '.join(self.without_results)}")
        return notes


def read_seqmap(path: Path) -> list[str]:
    """The sequence names of a TrackEval seqmap: the first line is a header, empty names are skipped."""
    text = read_text(path, "seqmap")
    names = []
    for number, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if number == 1 or not row or not row[0].strip():
            continue
        names.append(check_sequence_name(row[0].strip(), f"{path}:{number}"))
    if not names:
        raise InputError(f"{path}: seqmap lists no sequence (the first line is its header)")
    return names


def evaluation_layout(gt_root: Path, results: Path, seqmap: Path | None = None) -> EvaluationLayout:
    """The sequences to evaluate and their files; InputError in one line when there is nothing to evaluate."""
    gt_root, results = Path(gt_root), Path(results)
    if not gt_root.is_dir():
        raise InputError(f"{gt_root}: ground-truth root is not a folder")
    if not results.is_dir():
        raise InputError(f"{results}: results folder is not a folder")
    known = sorted(
        p.parent.parent.name for p in gt_root.glob("*/gt/gt.txt") if not p.parent.parent.name.startswith(".")
    )
    if seqmap is not None:
        names = read_seqmap(seqmap)
        for name in names:
            if name not in known:
                raise InputError(
                    f"{seqmap}: sequence {name!r} has no ground truth {gt_root / name / 'gt' / 'gt.txt'}"
                )
    elif not known:
        raise InputError(f"{gt_root}: no ground truth (<SEQ>/gt/gt.txt) in this folder")
    else:
        names = known

    folder = results / TRACKER_SUB_FOLDER if (results / TRACKER_SUB_FOLDER).is_dir() else results
    candidates = _visible(folder)
    files = {p.stem: p for p in candidates if p.suffix == ".txt" and p.is_file() and p.stem in names}
    ignored = [p for p in candidates if p not in files.values()]
    if folder != results:
        ignored += [p for p in _visible(results) if p != folder]  # TrackEval's outputs beside data/

    missing = [name for name in names if name not in files]
    if seqmap is not None and missing:
        raise InputError(
            f"{seqmap}: sequence {missing[0]!r} has no results file {folder / (missing[0] + '.txt')}"
        )
    if not files:
        raise InputError(
            f"{folder}: no results file for any ground-truth sequence (expected <SEQ>.txt for "
            f"{', '.join(names)})"
        )
    sequences = tuple(SequenceFiles(name, gt_root / name, files[name]) for name in names if name in files)
    return EvaluationLayout(sequences, folder, tuple(missing), tuple(sorted(ignored)))


def _visible(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if not p.name.startswith("."))


@dataclass(frozen=True)
class FolderMetrics:
    per_sequence: dict[str, SequenceMetrics]
    combined: SequenceMetrics
    benchmark: Benchmark


def evaluate_layout(layout: EvaluationLayout, benchmark: Benchmark | str | None = None) -> FolderMetrics:
    """Every metric of every sequence and COMBINED_SEQ. All files are read and checked before anything is
    evaluated; benchmark None infers it per sequence, and sequences that look like different benchmarks
    are refused (TrackEval evaluates one benchmark at a time)."""
    inputs = {files.name: files.read() for files in layout.sequences}
    chosen = {
        name: parse_benchmark(benchmark) if benchmark is not None else infer_benchmark(name, truth)
        for name, (truth, _, _) in inputs.items()
    }
    if len(set(chosen.values())) > 1:
        listed = ", ".join(f"{name}: {b.value}" for name, b in chosen.items())
        raise InputError(f"sequences look like different benchmarks ({listed}); choose one with --benchmark")
    per_sequence = {
        name: evaluate_sequence(truth, results, info, chosen[name])
        for name, (truth, results, info) in inputs.items()
    }
    combined = combine_sequences(list(per_sequence.values()))
    return FolderMetrics(per_sequence, combined, next(iter(chosen.values())))
