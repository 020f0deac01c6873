"""Progress bars on stderr, for every loop over frames (runs, perception) and over jobs (sweeps)."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator

from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from grasp_viewer.support.consoles import make_console

stderr = make_console(stderr=True)


@contextlib.contextmanager
def progress_bar(
    description: str, total: int, enabled: bool = True, unit: str = "frames"
) -> Iterator[Callable[[], None]]:
    """A rich progress bar of `total` units; yields the function that advances it by one."""
    if not enabled:
        yield lambda: None
        return
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(unit),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=stderr, transient=False) as progress:
        task = progress.add_task(description, total=total)
        yield lambda: progress.advance(task)


@contextlib.contextmanager
def note_if_slow(message: str, after_seconds: float = 2.0, enabled: bool = True) -> Iterator[None]:
    """Print `message` on stderr if the block is still running after `after_seconds`: a wait that is
    usually short (loading) but sometimes long (compiling) is explained, and otherwise not mentioned."""
    if not enabled:
        yield
        return
    timer = threading.Timer(after_seconds, lambda: stderr.print(f"[dim]{message}[/dim]"))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
