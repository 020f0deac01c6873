"""The commands' rich consoles. In a terminal they wrap at its width; off one (a pipe, a file, CI logs)
rich would wrap every line and squeeze every table into 80 columns, cutting numbers (`456…`, `0.9…`), so
there a line is as long as its content (up to OFF_TERMINAL_WIDTH characters), unless COLUMNS names a
width (the diff's tables are built to fit 80 columns with nothing cut, and tested at COLUMNS=80)."""

from __future__ import annotations

import os
from typing import Any

from rich.console import Console, ConsoleDimensions

OFF_TERMINAL_WIDTH = 10_000
"""Columns of a console whose stream is not a terminal: wider than any table the commands print."""


class _Console(Console):
    """rich's Console with its width decided at each print. rich reads COLUMNS once, when a console is
    made, and these are made at import: a console imported while COLUMNS was set kept that width for
    the process (a test's COLUMNS=80 wrapped another test's messages)."""

    def __init__(self, *, stderr: bool, width: int | None, **options: Any) -> None:
        super().__init__(stderr=stderr, width=width, **options)
        if width is None:
            self._width = None  # read COLUMNS and the terminal at each print (rich's size does)

    @property
    def size(self) -> ConsoleDimensions:
        isatty = getattr(self.file, "isatty", None)
        if self._width is None and not (isatty and isatty()) and not os.environ.get("COLUMNS"):
            return ConsoleDimensions(OFF_TERMINAL_WIDTH, super().size.height)
        return super().size

    @size.setter
    def size(self, new_size: tuple[int, int]) -> None:
        self._width, self._height = new_size


def make_console(*, stderr: bool = False, width: int | None = None, **options: Any) -> Console:
    """A rich console on stdout (or stderr): `width` columns when given, else as wide as its terminal, or
    off a terminal as wide as COLUMNS says when set (rich's own rule), unwrapped when not; decided at
    each print, so the stream and COLUMNS of that moment count."""
    return _Console(stderr=stderr, width=width, **options)
