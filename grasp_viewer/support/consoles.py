"""The commands' rich consoles. In a terminal they wrap at its width; off one (a pipe, a file, CI logs)
rich would wrap every line and squeeze every table into 80 columns, cutting numbers (`456…`, `0.9…`), so
there a line is as long as its content (up to OFF_TERMINAL_WIDTH characters)."""

from __future__ import annotations

import sys
from typing import Any

from rich.console import Console

OFF_TERMINAL_WIDTH = 10_000
"""Columns of a console whose stream is not a terminal: wider than any table the commands print."""


def make_console(*, stderr: bool = False, **options: Any) -> Console:
    """A rich console on stdout (or stderr), as wide as its terminal, or unwrapped off a terminal."""
    stream = sys.stderr if stderr else sys.stdout
    wide = not (hasattr(stream, "isatty") and stream.isatty())
    return Console(stderr=stderr, width=OFF_TERMINAL_WIDTH if wide else None, **options)
