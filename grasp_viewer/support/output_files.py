"""The commands' output files (CSV, JSON, results): written atomically; a write that fails is a one-line
error naming the file (exit code 2), not a traceback."""

from __future__ import annotations

from pathlib import Path

from tracker.errors import InputError
from tracker.io.atomic import atomic_file


def write_text(path: Path, text: str) -> None:
    """Write a text file atomically; InputError naming it when it cannot be written."""
    try:
        with atomic_file(path, text=True) as out:
            out.write(text)
    except OSError as error:
        raise InputError(f"{path}: cannot write ({error.strerror})") from None
