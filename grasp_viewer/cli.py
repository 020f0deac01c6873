"""The `grasp-viewer` command line: a Typer app whose commands live in grasp_viewer.commands.*.

Each command module exposes `register(app)`. Bad input anywhere surfaces as tracker.errors.InputError
and becomes one line on stderr and exit code 2; nothing else is caught here, so bugs keep their
tracebacks.
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from collections.abc import Sequence

import typer

from tracker.errors import InputError

COMMAND_MODULES = (
    "grasp_viewer.commands.run",
    "grasp_viewer.commands.replay",
    "grasp_viewer.commands.diff",
    "grasp_viewer.commands.eval",
    "grasp_viewer.commands.models",
    "grasp_viewer.commands.view",
    "grasp_viewer.commands.scenarios",
    "grasp_viewer.commands.ablate",
    "grasp_viewer.commands.tune",
)

app = typer.Typer(
    name="grasp-viewer",
    help="GRASPTrack tracker and visual debugger: run sequences, record every intermediate to Rerun, "
    "replay recordings and explain identity switches.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
)

for _module in COMMAND_MODULES:
    importlib.import_module(_module).register(app)


def _one_line_warning(message: Warning | str, *args: object, **kwargs: object) -> None:
    """Warnings about the input (e.g. NaN depth masked out) as one line, like errors."""
    print(f"grasp-viewer: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point; `argv` (without the program name) is for tests, default sys.argv[1:]."""
    # Rerun's SDK phones home unless told not to; a debugging tool for offline labs must not.
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    with warnings.catch_warnings():
        warnings.simplefilter("default", UserWarning)
        warnings.showwarning = _one_line_warning
        try:
            app(args=list(argv) if argv is not None else None, prog_name="grasp-viewer")
        except InputError as error:
            print(f"grasp-viewer: error: {error}", file=sys.stderr)
            sys.exit(2)


if __name__ == "__main__":
    main()
