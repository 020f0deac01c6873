"""The commands' rich consoles. In a terminal they wrap at its width; off one (a pipe, a file, CI logs)
rich would wrap every line and squeeze every table into 80 columns, cutting numbers (`456…`, `0.9…`), so
there a line is as long as its content (up to OFF_TERMINAL_WIDTH characters), unless COLUMNS names a
width (the diff's tables are built to fit 80 columns with nothing cut, and tested at COLUMNS=80)."""

from __future__ import annotations

import os
import sys
from typing import Any

from rich.console import Console

OFF_TERMINAL_WIDTH = 10_000
"""Columns of a console whose stream is not a terminal: wider than any table the commands print."""


def make_console(*, stderr: bool = False, width: int | None = None, **options: Any) -> Console:
    """A rich console on stdout (or stderr): `width` columns when given, else as wide as its terminal, or
    off a terminal as wide as COLUMNS says when set (rich's own rule), unwrapped when not."""
    stream = sys.stderr if stderr else sys.stdout
    if (
        width is None
        and not (hasattr(stream, "isatty") and stream.isatty())
        and not os.environ.get("COLUMNS")
    ):
        width = OFF_TERMINAL_WIDTH
    return Console(stderr=stderr, width=width, **options)
