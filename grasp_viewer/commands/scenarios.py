"""`grasp-viewer scenarios list|export`: the built-in synthetic scenarios, and writing one as a MOT folder."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from grasp_viewer.flags.options import seed_value
from grasp_viewer.support.consoles import make_console
from tracker.errors import InputError
from tracker.io.outputs import check_folder
from tracker.io.synthetic import SCENARIOS, load_scenario
from tracker.io.synthetic.export import export_mot_folder

console = make_console()
scenarios_app = typer.Typer(
    help="Synthetic scenarios: people walking past each other at different depths, with exact depth, "
    "masks and ground truth. `list` shows them; `export` writes one as a MOTChallenge folder.",
    no_args_is_help=True,
)


@scenarios_app.command("list")
def list_scenarios() -> None:
    """List the scenarios: name, what it shows, frames, image size and number of people."""
    table = Table("name", "description", "frames", "size", "people")
    for spec in SCENARIOS.values():
        scene = spec.scene()
        rig = scene.rig
        table.add_row(
            spec.name,
            spec.description,
            str(scene.length),
            f"{rig.width}x{rig.height}",
            str(len(scene.walkers)),
        )
    console.print(table)


@scenarios_app.command("export")
def export(
    name: Annotated[str, typer.Argument(help="Scenario name (see `grasp-viewer scenarios list`).")],
    directory: Annotated[
        Path, typer.Argument(help="Folder to write into; the sequence goes to DIRECTORY/NAME.")
    ],
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            help="Seed of the noise: image noise, detections and ReID embeddings (the layout is fixed).",
            callback=seed_value,
        ),
    ] = 0,
    frames: Annotated[
        int | None,
        typer.Option("--frames", min=1, help="Render this many frames. (default: the scenario's length)"),
    ] = None,
    size: Annotated[
        str | None,
        typer.Option(
            "--size",
            metavar="WIDTHxHEIGHT",
            help="Render at this image size in pixels: the same view, its focal length scaled with the "
            "width; the aspect ratio must stay the scenario's (e.g. 1920x1080 for a 960x540 scenario). "
            "(default: the scenario's size)",
            show_default=False,
        ),
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite",
            help="Replace an existing DIRECTORY/NAME once the new export is complete. "
            "(default: off, an existing folder is an error)",
        ),
    ] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
) -> None:
    """Write a scenario as a MOTChallenge folder: seqinfo.ini, img1/, gt/gt.txt (MOT17 with visibility),
    det/det.txt (noisy detections with scores), depth/ (16-bit PNG, millimetres), masks/ (16-bit PNG
    GT ids), camera.txt and a README.txt describing the layout. Written atomically."""
    check_folder(directory)  # before rendering
    sequence = load_scenario(name, seed=seed, frames=frames, size=None if size is None else image_size(size))
    with Progress(
        TextColumn(f"exporting {name}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not progress,
        transient=True,
    ) as bar:
        task = bar.add_task("frames", total=sequence.info.length)
        folder = export_mot_folder(
            sequence, directory, overwrite=overwrite, on_frame=lambda _: bar.advance(task)
        )
    console.print(f"wrote {folder} ({sequence.info.length} frames)")


def image_size(text: str) -> tuple[int, int]:
    """--size WIDTHxHEIGHT in pixels."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if match is None or min(int(match.group(1)), int(match.group(2))) < 1:
        raise InputError(f"--size {text!r}: expected WIDTHxHEIGHT in whole pixels, e.g. 1920x1080")
    return int(match.group(1)), int(match.group(2))


def register(app: typer.Typer) -> None:
    app.add_typer(scenarios_app, name="scenarios")
