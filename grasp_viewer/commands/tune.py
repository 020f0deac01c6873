"""`grasp-viewer tune SEQ... --param FIELD=LOW:HIGH ...`: search tracker parameters, HOTA the objective.

The trials (seeded random draws, or a grid) are drawn up front and run on cached perception like the
ablation rows: on the process pool, or through Ray Tune with `--backend ray` (the same trials, so the
same table). Prints the trials ranked by HOTA and the best config as `grasp-viewer run` flags, and writes
DIR/<sequences>[__<run>][__<inputs>]__tune.csv (grasp_viewer.run.output_names.sweep_stem).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table
from rich.text import Text

from grasp_viewer.flags.options import Sequences, SweepOptions, expand_options
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.output_names import sweep_stem
from grasp_viewer.studies.backends import check_backend
from grasp_viewer.studies.jobs import (
    OBJECTIVE,
    SCORES,
    Summary,
    check_sweep_outputs,
    percent,
    prepare_perception,
    sequences_with_gt,
)
from grasp_viewer.studies.searches import SearchKind, SearchParam, parse_param, run_search, search_trials
from grasp_viewer.support.consoles import make_console
from grasp_viewer.support.interrupts import said_when_stopped
from grasp_viewer.support.output_files import write_text
from tracker.config import TrackerConfig
from tracker.errors import InputError

DEFAULT_OUT = Path("recordings") / "tune"
SEARCHES: tuple[SearchKind, ...] = ("random", "grid")
console = make_console()


@said_when_stopped("no table written")  # the best of some trials is not the search's best
def tune(
    seqs: Sequences,
    *,
    param: Annotated[
        list[str],
        typer.Option(
            "--param",
            help="A TrackerConfig field to search, repeatable: FIELD=LOW:HIGH (uniform, in the field's unit; "
            "whole numbers for integer fields) or FIELD=A,B,C (choices), e.g. --param iou_threshold=0.2:0.5 "
            "--param voxel_size=0.2:1.0 --param association=iou2d,voxel. Other fields come from the "
            "tracker flags.",
            show_default=False,
        ),
    ],
    search: Annotated[
        str,
        typer.Option(
            "--search",
            help="`random` (--samples draws, seeded by --search-seed; floats rounded to 4 decimals) or "
            "`grid` (every combination of --grid-points values per range and every choice).",
        ),
    ] = "random",
    samples: Annotated[int, typer.Option("--samples", min=1, help="Trials of a random search.")] = 16,
    grid_points: Annotated[
        int, typer.Option("--grid-points", min=2, help="Values per range in a grid search, ends included.")
    ] = 3,
    search_seed: Annotated[int, typer.Option("--search-seed", help="Seed of the random search.")] = 0,
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder for <SEQS>__tune.csv (every trial; written atomically; <SEQS>: the sequences, and "
            "the tracker and perception flags that are not the defaults).",
        ),
    ] = DEFAULT_OUT,
    options: RunOptions,
    sweep: SweepOptions,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Search tracker parameters on sequences with ground truth; print the trials and the best config."""
    kind = next((k for k in SEARCHES if k == search), None)
    if kind is None:
        raise InputError(f"--search must be one of {', '.join(SEARCHES)}; got {search!r}")
    base = tracker.config
    params = [parse_param(text, base) for text in param]
    trials = search_trials(
        params,
        search=kind,
        samples=samples,
        seed=search_seed,
        grid_points=grid_points,
    )
    runs_on = check_backend(sweep.backend, sweep.address)
    sequences = sequences_with_gt(seqs, options.seed, options.frames)
    names = [sequence.info.name for _, sequence in sequences]
    seeds = () if options.seed is None else (options.seed,)
    csv_path = out / f"{sweep_stem(names, tracker.run_name, perception, options.frames, seeds)}__tune.csv"
    check_sweep_outputs({"the trials table": csv_path, "--json": sweep.json_path}, sequences, perception)
    configs = [base.replace(**values) for values in trials]
    choice = prepare_perception(sequences, perception, configs, progress=options.progress)
    rows = run_search(
        trials,
        params,
        base,
        [spec for spec, _ in sequences],
        choice,
        benchmark=options.benchmark,
        backend=runs_on,
        workers=sweep.workers,
        address=sweep.address,
        progress=options.progress,
    )
    ranking = ranked(rows)
    how = f"{search}, seed {search_seed}" if search == "random" else f"grid, {grid_points} points per range"
    console.print(
        trials_table(ranking, trials, params, f"{len(trials)} trials on {', '.join(names)} ({how})")
    )
    best_index, best = ranking[0]
    flags = run_flags(tracker.preset_name, configs[best_index])
    flags += "".join(
        f" {flag} {value}"
        for flag, value in (("--frames", options.frames), ("--seed", options.seed))
        if value is not None
    )
    console.print(
        f"best: {best.label} (HOTA {percent(best.metrics[OBJECTIVE])}): {_values(trials[best_index])}"
    )
    # soft_wrap: the command stays one line, to copy.
    console.print(f"  run it: grasp-viewer run {' '.join(seqs)} {flags}", soft_wrap=True)
    write_text(csv_path, trials_csv(rows, trials, params))
    console.print(f"  trials {csv_path}")
    if sweep.json_path is not None:
        write_text(sweep.json_path, trials_json(ranking, trials, configs, names))
        console.print(f"  json   {sweep.json_path}")


def ranked(rows: list[Summary]) -> list[tuple[int, Summary]]:
    """(trial index, row), best HOTA first; equal HOTA keeps trial order (a stable, deterministic rank)."""
    return sorted(enumerate(rows), key=lambda item: (-item[1].metrics[OBJECTIVE], item[0]))


def _values(values: dict[str, Any]) -> str:
    return " ".join(f"{name}={value}" for name, value in values.items())


def run_flags(preset_name: str, config: TrackerConfig) -> str:
    """`--preset P --set FIELD=VALUE ...` for every field where config differs from the preset."""
    changed = TrackerChoice(preset_name, config).changes
    return " ".join([f"--preset {preset_name}", *(f"--set {k}={str(v).lower()}" for k, v in changed.items())])


def trials_table(
    ranking: list[tuple[int, Summary]], trials: list[dict[str, Any]], params: list[SearchParam], title: str
) -> Table:
    """The trials ranked by the objective, as a terminal table."""
    table = Table(title=Text(title))
    table.add_column("rank", justify="right")
    table.add_column("trial", justify="right")
    for p in params:
        table.add_column(p.name, justify="right")
    for name in SCORES:
        table.add_column(name, justify="right")
    table.add_column("frames/s", justify="right")
    for rank, (index, row) in enumerate(ranking, start=1):
        table.add_row(
            str(rank),
            str(index + 1),
            *(str(trials[index][p.name]) for p in params),
            *(percent(row.metrics[name]) for name in SCORES),
            f"{row.tracker_fps:.1f}",
            style="bold" if rank == 1 else None,
        )
    return table


def trials_csv(rows: list[Summary], trials: list[dict[str, Any]], params: list[SearchParam]) -> str:
    """One line per trial, in trial order: its values, HOTA/AssA/IDF1 (percent), frames and timing."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["trial", *(p.name for p in params), *SCORES, "frames", "tracker_seconds", "tracker_fps"])
    for index, row in enumerate(rows):
        writer.writerow(
            [
                index + 1,
                *(trials[index][p.name] for p in params),
                *(percent(row.metrics[name]) for name in SCORES),
                row.frames,
                f"{row.tracker_seconds:.4f}",
                f"{row.tracker_fps:.1f}",
            ]
        )
    return text.getvalue()


def trials_json(
    ranking: list[tuple[int, Summary]],
    trials: list[dict[str, Any]],
    configs: list[TrackerConfig],
    sequence_names: list[str],
) -> str:
    """The search as JSON: every trial's values, metrics per sequence and combined, and its config."""

    def entry(index: int, row: Summary) -> dict[str, Any]:
        return {
            "trial": index + 1,
            "values": trials[index],
            "metrics": dict(row.metrics),
            "frames": row.frames,
            "tracker_seconds": row.tracker_seconds,
        }

    best_index, best = ranking[0]
    payload = {
        "objective": OBJECTIVE,
        "sequences": sequence_names,
        "best": {**entry(best_index, best), "config": configs[best_index].to_dict()},
        "trials": [entry(index, row) for index, row in sorted(ranking, key=lambda item: item[0])],
    }
    return json.dumps(payload, indent=2) + "\n"


def register(app: typer.Typer) -> None:
    app.command("tune")(expand_options(tune))
