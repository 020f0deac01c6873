"""`grasp-viewer ablate SEQ... --study NAME`: the paper's ablation tables with this project's numbers.

Perception is computed once per sequence (and cached); then every (row, sequence) pair is an independent
tracker run on the process pool or on Ray (grasp_viewer.studies.backends). Prints HOTA, AssA, IDF1 (percent,
combined over the sequences) and tracker frames/s per row, and writes DIR/<SEQS>__<study>.csv and .png,
<SEQS> naming the sequences and the flags that are not the defaults (output_names.sweep_stem), so that
a study of other sequences never overwrites them.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from grasp_viewer.flags.options import Sequences, SweepOptions, expand_options
from grasp_viewer.run.choices import DEFAULT_PRESET, PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.output_names import sweep_stem
from grasp_viewer.studies import depth_noise
from grasp_viewer.studies.backends import check_backend, run_jobs
from grasp_viewer.studies.jobs import (
    SCORES,
    Job,
    Summary,
    check_sweep_outputs,
    percent,
    prepare_perception,
    sequences_with_gt,
    summarise,
)
from grasp_viewer.support.consoles import make_console
from grasp_viewer.support.interrupts import said_when_stopped
from grasp_viewer.support.output_files import write_text
from tracker.ablation import STUDIES, Study, study
from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.io.atomic import atomic_file
from tracker.metrics import COMBINED

DEFAULT_OUT = Path("recordings") / "ablations"
console = make_console()


# --- the command ----------------------------------------------------------------------------------------
@said_when_stopped("no table written")  # a table of some rows' runs would be wrong
def ablate(
    seqs: Sequences,
    *,
    study_name: Annotated[
        str,
        typer.Option(
            "--study",
            help=f"Which table: {', '.join(STUDIES)}, depth-noise (tracker/ablation.py documents every row). "
            "components: the paper's rows from OC-SORT (its baseline) and OC-SORT with BYTE to GRASPTrack; "
            "overview: the presets beside them; cues: box, mask and voxel IoU (with box projection, with "
            "the box-centre principal point) on one perception, so voxel minus mask IoU is what depth adds; "
            "ocr-cloud: which track shape OCR compares with; voxel-size 0.02..1.0 (in the depth's unit: "
            "metres, or relative [0, 255] units); occlusion-alpha 1..5; projection mask vs box. "
            "depth-noise: iou2d vs voxel association under --depth synthetic-mono at noise levels "
            f"{', '.join(f'{v:g}' for v in depth_noise.LEVELS)} on synthetic scenes (README: "
            f"{', '.join(depth_noise.SCENES)}), with --seeds.",
        ),
    ] = "components",
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder for <SEQS>__<study>.csv and .png (written atomically; <SEQS>: the sequences, and "
            "the tracker and perception flags that are not the defaults).",
        ),
    ] = DEFAULT_OUT,
    seeds: Annotated[
        str | None,
        typer.Option(
            "--seeds",
            help="Seeds of the synthetic scenarios, comma-separated (e.g. 0,1,2): every scenario runs once "
            "per seed, each run a sequence of its own. (default: --seed)",
        ),
    ] = None,
    options: RunOptions,
    sweep: SweepOptions,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Re-run the tracker on cached perception for each row of an ablation study and print its table."""
    seed_list = _seeds(seeds, options.seed)
    if study_name == "depth-noise":
        _depth_noise(seqs, out, seed_list, options, sweep, tracker, perception)
        return
    if seeds is not None:
        raise InputError(
            "--seeds: only --study depth-noise runs every scenario once per seed; for this study choose "
            "one with --seed"
        )
    if study_name not in STUDIES:
        known = ", ".join([*STUDIES, "depth-noise"])
        raise InputError(f"--study: unknown study {study_name!r}; known: {known}")
    chosen = study(study_name)
    configs = row_configs(chosen, tracker)
    runs_on = check_backend(sweep.backend, sweep.address)
    sequences = sequences_with_gt(seqs, options.seed, options.frames)
    names = [sequence.info.name for _, sequence in sequences]
    stem = sweep_stem(names, tracker.run_name, perception, options.frames, seed_list)
    csv_path, png_path = out / f"{stem}__{chosen.name}.csv", out / f"{stem}__{chosen.name}.png"
    check_sweep_outputs(
        {"the table": csv_path, "the plot": png_path, "--json": sweep.json_path}, sequences, perception
    )
    choice = prepare_perception(sequences, perception, list(configs.values()), progress=options.progress)
    jobs = [
        Job(name, spec, config.to_dict(), choice, options.benchmark)
        for name, config in configs.items()
        for spec, _ in sequences
    ]
    results = run_jobs(
        jobs,
        backend=runs_on,
        workers=sweep.workers,
        address=sweep.address,
        progress=options.progress,
        description=chosen.name,
    )
    rows = [summarise(name, results) for name in configs]
    if tracker.run_name != DEFAULT_PRESET:
        names.append(f"from {tracker.run_name}")  # the titles say which base the rows changed
    console.print(ablation_table(chosen, rows, names))
    write_text(csv_path, ablation_csv(chosen, rows, names))
    plot_study(chosen, rows, names, png_path)
    console.print(f"  table {csv_path}\n  plot  {png_path}")
    if sweep.json_path is not None:
        write_text(sweep.json_path, ablation_json(chosen, configs, rows, names))
        console.print(f"  json  {sweep.json_path}")


def _seeds(text: str | None, seed: int | None) -> list[int]:
    if text is None:
        return [0 if seed is None else seed]
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--seeds {text!r}: expected integers separated by commas (e.g. 0,1,2)") from None
    if not values or any(v < 0 for v in values):
        raise InputError(f"--seeds {text!r}: expected non-negative integers separated by commas")
    return values


def _depth_noise(
    seqs: list[str],
    out: Path,
    seeds: list[int],
    options: RunOptions,
    sweep: SweepOptions,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    if "association" in tracker.changes:
        raise InputError("--study depth-noise varies association itself; leave out --association")
    runs_on = check_backend(sweep.backend, sweep.address)
    sequences = depth_noise.sequences_over_seeds(seqs, seeds, options.frames)
    names = sorted({sequence.info.name for _, sequence in sequences})
    stem = sweep_stem(names, tracker.run_name, perception, options.frames, seeds)
    csv_path, png_path = out / f"{stem}__depth-noise.csv", out / f"{stem}__depth-noise.png"
    check_sweep_outputs({"the table": csv_path, "the plot": png_path}, sequences, perception)
    cells = depth_noise.run_study(
        sequences,
        tracker.config,
        perception,
        benchmark=options.benchmark,
        backend=runs_on,
        workers=sweep.workers,
        address=sweep.address,
        progress=options.progress,
    )
    title = (
        f"iou2d vs voxel under monocular-like depth on {', '.join(names)}, seeds {', '.join(map(str, seeds))}"
    )
    console.print(depth_noise.noise_table(cells, title))
    write_text(csv_path, depth_noise.noise_csv(cells))
    depth_noise.plot_noise(cells, title, png_path)
    console.print(f"  table {csv_path}\n  plot  {png_path}")


def row_configs(chosen: Study, tracker: TrackerChoice) -> dict[str, TrackerConfig]:
    """Each row's config: the row's changes to the tracker flags' config (GRASPTrack when no flag is
    given). A flag that sets a field the study itself varies is refused rather than overridden."""
    varied = {name for row in chosen.rows for name in row.changes}
    clash = sorted(varied & set(tracker.changes))
    if clash:
        raise InputError(
            f"--study {chosen.name} varies {', '.join(clash)} itself; leave out the flags that set them"
        )
    return {row.name: tracker.config.replace(**row.changes) for row in chosen.rows}


def _display_name(chosen: Study, name: str) -> str:
    if name in chosen.notes:
        return f"{name} ({chosen.notes[name]})"
    if chosen.varied is not None and name == chosen.reference:
        return f"{name} (default)"
    return name


def ablation_table(chosen: Study, rows: list[Summary], sequence_names: list[str]) -> Table:
    """The study's table: one row per study row, HOTA/AssA/IDF1 in percent (3 decimals), ID switches,
    OCR's matches, the share of stage-1 overlapping pairs at voxel IoU exactly 1 (rows with clouds) and
    frames/s."""
    title = f"{chosen.title} on {', '.join(sequence_names)}"
    table = Table(title=Text(title))
    cells = [
        [
            *(percent(row.metrics[name]) for name in SCORES),
            str(int(row.metrics["IDSW"])),
            str(ocr_matches(row)),
            _share(row.saturated_share),
            f"{row.tracker_fps:.1f}",
        ]
        for row in rows
    ]
    # Numbers are never cut to fit a narrow terminal (what is not a TTY gets 80 columns): the row names
    # wrap instead.
    table.add_column(chosen.varied or "Row", overflow="fold")
    for k, name in enumerate((*SCORES, "IDSW", "OCR", "IoU=1", "frames/s")):
        width = max(len(line[k]) for line in cells) if cells else 0
        table.add_column(name, justify="right", no_wrap=True, min_width=width)
    for row, line in zip(rows, cells, strict=True):
        table.add_row(
            _display_name(chosen, row.label), *line, style="bold" if row.label == chosen.reference else None
        )
    return table


def ocr_matches(row: Summary) -> int:
    """The matches OCR made over the row's runs (0 where it never ran)."""
    ocr = row.stages.get("ocr")
    return 0 if ocr is None else ocr.matches


def _share(value: float) -> str:
    return "–" if math.isnan(value) else f"{100 * value:.1f} %"


def _changes(chosen: Study, name: str) -> str:
    changes = chosen.row(name).changes
    return "; ".join(f"{field}={value}" for field, value in changes.items()) or "none (GRASPTrack)"


def ablation_csv(chosen: Study, rows: list[Summary], sequence_names: list[str]) -> str:
    """The printed table as CSV, one line per row, with what the row changes and the sequences it ran on
    (per-sequence numbers are in --json)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(
        [
            "study",
            "row",
            "changes",
            "sequences",
            *SCORES,
            "IDSW",
            "ocr_candidates",
            "ocr_past_gate",
            "ocr_matches",
            "pairs_at_voxel_iou_1_percent",
            "frames",
            "tracker_seconds",
            "tracker_fps",
        ]
    )
    for row in rows:
        ocr = row.stages.get("ocr")
        writer.writerow(
            [
                chosen.name,
                row.label,
                _changes(chosen, row.label),
                " ".join(sequence_names),
                *(percent(row.metrics[name]) for name in SCORES),
                int(row.metrics["IDSW"]),
                0 if ocr is None else ocr.box_candidates,
                0 if ocr is None else ocr.past_gate,
                ocr_matches(row),
                "" if math.isnan(row.saturated_share) else f"{100 * row.saturated_share:.1f}",
                row.frames,
                f"{row.tracker_seconds:.4f}",
                f"{row.tracker_fps:.1f}",
            ]
        )
    return text.getvalue()


def ablation_json(
    chosen: Study, configs: dict[str, TrackerConfig], rows: list[Summary], sequence_names: list[str]
) -> str:
    """The study as JSON: each row's config changes, its metrics per sequence and combined, and the
    configs."""
    payload = {
        "study": chosen.name,
        "title": chosen.title,
        "sequences": sequence_names,
        "rows": [
            {
                "name": row.label,
                "changes": dict(chosen.row(row.label).changes),
                "config": configs[row.label].to_dict(),
                "frames": row.frames,
                "tracker_seconds": row.tracker_seconds,
                "tracker_fps": row.tracker_fps,
                "metrics": {
                    **{name: dict(m) for name, m in row.per_sequence.items()},
                    COMBINED: dict(row.metrics),
                },
                "stages": {name: dataclasses.asdict(counts) for name, counts in row.stages.items()},
                "clouds": None if row.clouds is None else row.clouds.summary(),
            }
            for row in rows
        ],
    }
    return json.dumps(payload, indent=2) + "\n"


def plot_study(chosen: Study, rows: list[Summary], sequence_names: list[str], path: Path) -> None:
    """PNG of HOTA/AssA/IDF1: grouped bars per row (bars studies) or lines over the varied value, the
    reference row (baseline or GRASPTrack's default) marked."""
    # The Agg canvas directly: no pyplot, so no GUI backend and no global figure state.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    scores = {name: [100 * row.metrics[name] for row in rows] for name in SCORES}
    labels = [row.label for row in rows]
    reference = labels.index(chosen.reference)
    if chosen.plot == "bars":
        width = 0.8 / len(SCORES)
        for k, name in enumerate(SCORES):
            positions = [i + (k - (len(SCORES) - 1) / 2) * width for i in range(len(rows))]
            bars = axes.bar(positions, scores[name], width, label=name)
            axes.bar_label(bars, fmt="%.1f", fontsize=7, padding=2)
        axes.axvspan(reference - 0.45, reference + 0.45, color="0.9", zorder=0, label=chosen.reference)
        axes.set_xticks(range(len(rows)), [_display_name(chosen, name) for name in labels])
        axes.set_ylim(0, 105)
    else:
        values = [chosen.row(name).changes[chosen.varied] for name in labels]
        numeric = [i for i, value in enumerate(values) if value is not None]
        for name in SCORES:
            axes.plot(
                [values[i] for i in numeric], [scores[name][i] for i in numeric], marker="o", label=name
            )
        if values[reference] is None:
            # The default is a rule, not a value on the axis (the voxel edge chosen per frame): its scores
            # are horizontal lines across the fixed values.
            for k, name in enumerate(SCORES):
                label = (
                    f"{chosen.reference} ({chosen.notes.get(chosen.reference, 'the rule')})"
                    if k == 0
                    else None
                )
                axes.axhline(scores[name][reference], color=f"C{k}", linestyle="--", linewidth=1, label=label)
        else:
            axes.axvline(
                values[reference], color="0.5", linestyle="--", label=f"default ({chosen.reference})"
            )
        axes.set_xlabel(chosen.varied or "")
        axes.set_xticks([values[i] for i in numeric])
    axes.set_ylabel("score (%)")
    axes.set_title(f"{chosen.title} on {', '.join(sequence_names)}")
    figure.legend(loc="outside lower center", ncols=len(SCORES) + 1, fontsize=8)
    try:
        with atomic_file(path) as out:
            figure.savefig(out, format="png", dpi=120)
    except OSError as error:
        raise InputError(f"{path}: cannot write ({error.strerror})") from None


def register(app: typer.Typer) -> None:
    app.command("ablate")(expand_options(ablate))
