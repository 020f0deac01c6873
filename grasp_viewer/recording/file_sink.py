"""Rerun's file sink on a disk that fills up: a failed write is only logged by Rerun ("Failed to write log
stream ... No space left on device"), its file-writer thread stops, logging goes on as if written, and a
flush that was waiting when the thread stopped waits forever (a flush started afterwards raises "File-
writer thread shut down prematurely" at once). So the writers flush in short waits, each a new flush,
at each send and at the end: a stopped sink raises within a wait, and becomes one line naming the file
and the room left on its disk (InputError; the writer then removes its partial file). A flush whose file
stops growing for STALL_SECONDS counts as stopped too.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import rerun as rr

from grasp_viewer.recording.layout import recording_file
from tracker.errors import InputError, first_line

WAIT_SECONDS = 1.0
"""One wait of a flush (a stopped sink is found at the next)."""
STALL_SECONDS = 120.0
"""How long a flush may go on with its file not growing before the sink counts as stopped."""


def flush(rec: rr.RecordingStream, path: Path) -> None:
    """Everything logged to `rec` so far written into its file `path`, or InputError naming the file
    when the sink has stopped (a write failed: a full disk, a file too large)."""
    waited, size = 0.0, _size(path)
    while True:
        try:
            rec.flush(timeout_sec=WAIT_SECONDS)
            return
        except (RuntimeError, TimeoutError) as error:
            grown = _size(path)
            waited = 0.0 if grown != size else waited + WAIT_SECONDS
            size = grown
            if "shut down" in str(error) or waited >= STALL_SECONDS:
                free = shutil.disk_usage(path.parent).free / 2**20
                raise InputError(
                    f"{recording_file(path)}: Rerun could not write the recording ({first_line(error)}), "
                    f"{free:.0f} MiB left on its disk: is it full, or the file too large for it?"
                ) from None


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1
