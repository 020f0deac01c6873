"""The depth-noise study (`ablate --study depth-noise`): 2D IoU against voxel IoU as monocular depth gets
worse, on synthetic scenes with several seeds.

Every cell is one association (`iou2d`, `voxel`) at one level of `--depth synthetic-mono` (0 = exact
inverse depth scaled to [0, 255], 1 = the default monocular effects, 4 = clearly broken), run on every
(scenario, seed) and combined as TrackEval's COMBINED_SEQ: ID switches (summed), HOTA, AssA, IDF1. It
answers: up to which depth error does voxel IoU make fewer ID switches than 2D IoU, and where does it
start to hurt. Perception is computed once per (sequence, level) and cached; the runs go to the process
pool or Ray like every sweep.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rich.table import Table

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.service import SequenceSpec
from grasp_viewer.studies.backends import Backend, run_jobs
from grasp_viewer.studies.jobs import Job, JobResult, prepare_perception, sequences_with_gt
from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.io.atomic import atomic_file
from tracker.io.sequence import Sequence as TrackedSequence
from tracker.metrics import SequenceMetrics, combine_sequences

LEVELS = (0.0, 0.5, 1.0, 2.0, 4.0)
ASSOCIATIONS = ("iou2d", "voxel")
SCORES = ("HOTA", "AssA", "IDF1")
SCENES = ("demo", "crossing", "crowd", "dance", "approach")
"""The scenes the README's table runs on."""


@dataclass(frozen=True)
class NoiseCell:
    """One association at one noise level, combined over every (scenario, seed)."""

    level: float
    association: str
    metrics: Mapping[str, float]
    per_sequence: Mapping[str, SequenceMetrics]
    """'<scenario> seed <n>' -> that run's metrics."""
    frames: int
    tracker_seconds: float

    @property
    def idsw(self) -> int:
        return int(self.metrics["IDSW"])


def sequences_over_seeds(
    specs: list[str], seeds: Sequence[int], frames: int | None
) -> list[tuple[SequenceSpec, TrackedSequence]]:
    """Every named sequence once per seed (a seed changes a scenario's noise, not a real sequence)."""
    out: list[tuple[SequenceSpec, TrackedSequence]] = []
    for seed in seeds:
        out += sequences_with_gt(specs, seed, frames)
    return out


def _label(level: float, association: str) -> str:
    return f"{level:g}|{association}"


def _sequence_label(spec: SequenceSpec, result: JobResult) -> str:
    return result.sequence if spec.seed is None else f"{result.sequence} seed {spec.seed}"


def run_study(
    sequences: list[tuple[SequenceSpec, TrackedSequence]],
    base: TrackerConfig,
    choice: PerceptionChoice,
    *,
    levels: Sequence[float] = LEVELS,
    benchmark: str | None,
    backend: Backend,
    workers: int | None,
    address: str | None,
    progress: bool,
) -> list[NoiseCell]:
    """Every (level, association) cell, levels ascending, iou2d before voxel."""
    configs = {name: base.replace(association=name) for name in ASSOCIATIONS}
    jobs = []
    for level in levels:
        noisy = dataclasses.replace(choice, depth="synthetic-mono", depth_noise=level)
        prepared = prepare_perception(sequences, noisy, list(configs.values()), progress=progress)
        jobs += [
            Job(_label(level, name), spec, config.to_dict(), prepared, benchmark)
            for name, config in configs.items()
            for spec, _ in sequences
        ]
    results = run_jobs(
        jobs, backend=backend, workers=workers, address=address, progress=progress, description="depth-noise"
    )
    cells = []
    for level in levels:
        for name in ASSOCIATIONS:
            chosen = [
                (job, r) for job, r in zip(jobs, results, strict=True) if r.label == _label(level, name)
            ]
            per_sequence = {_sequence_label(job.sequence, r): r.metrics for job, r in chosen}
            metrics = (
                combine_sequences([r.metrics for _, r in chosen]) if len(chosen) > 1 else chosen[0][1].metrics
            )
            cells.append(
                NoiseCell(
                    level,
                    name,
                    metrics,
                    per_sequence,
                    sum(r.frames for _, r in chosen),
                    sum(r.tracker_seconds for _, r in chosen),
                )
            )
    return cells


def _by_level(cells: list[NoiseCell]) -> dict[float, dict[str, NoiseCell]]:
    table: dict[float, dict[str, NoiseCell]] = {}
    for cell in cells:
        table.setdefault(cell.level, {})[cell.association] = cell
    return table


def noise_table(cells: list[NoiseCell], title: str) -> Table:
    """Per level: ID switches of both associations side by side, then HOTA, AssA, IDF1 of each."""
    table = Table(title=title)
    table.add_column("noise", justify="right")
    for name in ("IDSW", *SCORES):
        for association in ASSOCIATIONS:
            table.add_column(f"{name} {association}", justify="right")
    for level, row in _by_level(cells).items():
        values = [str(row[a].idsw) for a in ASSOCIATIONS]
        values += [f"{100 * row[a].metrics[name]:.1f}" for name in SCORES for a in ASSOCIATIONS]
        table.add_row(f"{level:g}", *values)
    return table


def noise_csv(cells: list[NoiseCell]) -> str:
    """One line per cell and per sequence (sequence 'COMBINED' for the combined row)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(
        ["study", "noise", "association", "sequence", "IDSW", *SCORES, "frames", "tracker_seconds"]
    )
    for cell in cells:
        rows = [("COMBINED", cell.metrics), *cell.per_sequence.items()]
        for sequence, metrics in rows:
            scores = [f"{100 * metrics[name]:.3f}" for name in SCORES]
            extra = [cell.frames, f"{cell.tracker_seconds:.3f}"] if sequence == "COMBINED" else ["", ""]
            writer.writerow(
                [
                    "depth-noise",
                    f"{cell.level:g}",
                    cell.association,
                    sequence,
                    int(metrics["IDSW"]),
                    *scores,
                    *extra,
                ]
            )
    return text.getvalue()


def plot_noise(cells: list[NoiseCell], title: str, path: Path) -> None:
    """PNG: ID switches, HOTA, AssA and IDF1 over the noise level, one curve per association."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 6.5), layout="constrained")
    FigureCanvasAgg(figure)
    by_level = _by_level(cells)
    levels = list(by_level)
    for k, name in enumerate(("IDSW", *SCORES)):
        axes = figure.add_subplot(2, 2, k + 1)
        for association in ASSOCIATIONS:
            values = [
                by_level[lv][association].idsw
                if name == "IDSW"
                else 100 * by_level[lv][association].metrics[name]
                for lv in levels
            ]
            axes.plot(levels, values, marker="o", label=association)
        axes.set_xlabel("monocular depth noise level (0 = exact inverse depth)")
        axes.set_ylabel("ID switches" if name == "IDSW" else f"{name} (%)")
        axes.set_xticks(levels)
        axes.grid(alpha=0.3)
        axes.legend()
    figure.suptitle(title)
    try:
        with atomic_file(path) as out:
            figure.savefig(out, format="png", dpi=110)
    except OSError as error:
        raise InputError(f"{path}: cannot write ({error.strerror})") from None
