"""`grasp-viewer models`: every model adapter, where it looks for weights, whether they are there, and the
command that fetches them on a machine with internet (nothing is ever downloaded by this program).

Model directories are searched in order: each `--models-dir`, then $GRASP_MODELS_DIR, then the project's
shared data folder when present ($GRASP_SHARED/data/models, else ../shared/data/models beside the
checkout; it holds the two small ONNX models), then ~/.cache/grasp-viewer/models.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from grasp_viewer.support.consoles import make_console
from tracker.perception.base import ModelStatus
from tracker.perception.onnx_models import MODELS_DIR_ENV

ADAPTER_MODULES = (
    "tracker.perception.yolox",
    "tracker.perception.reid",
    "tracker.perception.depth_anything",
    "tracker.perception.efficienttam",
)
"""Modules that expose `model_status() -> list[ModelStatus]`, in the order they are listed."""

_CHECKOUT = Path(__file__).resolve().parents[2]


def shared_models_dir() -> Path | None:
    """The shared data folder's models/ ($GRASP_SHARED/data/models, else ../shared beside the checkout)."""
    shared = os.environ.get("GRASP_SHARED")
    folder = (
        Path(shared).expanduser() / "data" / "models"
        if shared
        else _CHECKOUT.parent / "shared" / "data" / "models"
    )
    return folder if folder.is_dir() else None


def configure_model_dirs(models_dirs: list[Path]) -> None:
    """Put the given folders first and the shared models folder last in $GRASP_MODELS_DIR for this
    process, where every adapter's search (`tracker.perception.onnx_models.model_search_dirs`) reads it
    (before the user cache)."""
    entries = [str(Path(d).expanduser()) for d in models_dirs]
    entries += [e for e in os.environ.get(MODELS_DIR_ENV, "").split(os.pathsep) if e]
    shared = shared_models_dir()
    if shared is not None and str(shared) not in entries:
        entries.append(str(shared))
    os.environ[MODELS_DIR_ENV] = os.pathsep.join(dict.fromkeys(entries))


def adapter_statuses() -> list[tuple[str, list[ModelStatus] | str]]:
    """(module, its statuses) per adapter module, or (module, why it is unavailable)."""
    rows: list[tuple[str, list[ModelStatus] | str]] = []
    for name in ADAPTER_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name != name:
                raise  # the adapter exists but something it imports is missing: a real failure
            rows.append((name, "adapter not installed (module missing)"))
            continue
        status = getattr(module, "model_status", None)
        if status is None:
            rows.append((name, "adapter has no model_status()"))
            continue
        rows.append((name, list(status())))
    return rows


def models(
    models_dir: Annotated[
        list[Path] | None,
        typer.Option(
            "--models-dir", help="A folder with detector/, reid/ and checkpoint folders; repeatable."
        ),
    ] = None,
) -> None:
    """List the model adapters, where each looks for its weights, and how to get missing weights."""
    configure_model_dirs(models_dir or [])
    console = make_console(soft_wrap=False)
    table = Table(title="Model weights (local files only; nothing is downloaded)", show_lines=True)
    # Folding instead of ellipses: a cut path is useless to the reader.
    table.add_column("adapter", style="bold", overflow="fold")
    table.add_column("model", overflow="fold")
    table.add_column("weights", overflow="fold")
    table.add_column("looked in", overflow="fold")
    missing: list[ModelStatus] = []
    for module, statuses in adapter_statuses():
        if isinstance(statuses, str):
            table.add_row(module.rsplit(".", 1)[-1], "-", f"[yellow]{statuses}[/]", "-")
            continue
        for status in statuses:
            found = f"[green]{status.found}[/]" if status.found else "[red]missing[/]"
            table.add_row(status.adapter, status.model, found, "\n".join(status.searched))
            if status.found is None:
                missing.append(status)
    console.print(table)
    if missing:
        console.print("\n[bold]To get the missing weights[/] (on a machine with internet):")
        for status in missing:
            console.print(f"\n# {status.model}", markup=False, highlight=False)
            # soft_wrap keeps each command on one line so that it can be copied and pasted.
            console.print(status.fetch_command, markup=False, highlight=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("models")(models)
