"""Rerun's file sink on a disk that fills up: a failed write is only logged by Rerun ("Failed to write log
stream ... No space left on device"), its file-writer thread stops, logging goes on as if written, and a
flush that was waiting when the thread stopped waits forever (a flush started afterwards raises "File-
writer thread shut down prematurely" at once). So the writers flush in short waits, each a new flush,
at each send and at the end: a stopped sink raises within a wait, and becomes one line naming the file
and the room left on its disk (InputError; the writer then removes its partial file). A flush whose file
stops growing for STALL_SECONDS counts as stopped too, or for FULL_DISK_SECONDS on a disk with no room.
Rerun's disconnect, and its shutdown at exit, push what is still batched into the stopped sink, whose
queue no longer drains, and then never return: a writer that failed lets go of its recording with
`abandon` instead.
"""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import rerun as rr

from grasp_viewer.recording.layout import recording_file
from tracker.errors import InputError, first_line

WAIT_SECONDS = 1.0
"""One wait of a flush (a stopped sink is found at the next)."""
STALL_SECONDS = 120.0
"""How long a flush may go on with its file not growing before the sink counts as stopped."""
FULL_DISK_MIB = 1.0
FULL_DISK_SECONDS = 3.0
"""A flush whose file has not grown for this long while its disk has less than FULL_DISK_MIB free has
stopped: Rerun's writer thread does not always say so, and the stall rule alone would wait minutes."""
ABANDON_SECONDS = 10.0
"""How long a failed writer waits for its recording's disconnect (a healthy sink closes well within it)."""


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
            free = shutil.disk_usage(path.parent).free / 2**20
            full = free < FULL_DISK_MIB and waited >= FULL_DISK_SECONDS
            if "shut down" in str(error) or full or waited >= STALL_SECONDS:
                raise InputError(
                    f"{recording_file(path)}: Rerun could not write the recording ({first_line(error)}), "
                    f"{free:.0f} MiB left on its disk: is it full, or the file too large for it?"
                ) from None


def abandon(rec: rr.RecordingStream) -> None:
    """Disconnect a recording that failed (its sink perhaps stopped by a full disk) without hanging: the
    disconnect runs in a thread of its own, waited for at most ABANDON_SECONDS, and Rerun's shutdown at
    exit, which would wait on a stopped sink the same way, is not run (every writer disconnects its own
    recordings, so it has nothing left to flush)."""
    rr.unregister_shutdown()
    closing = threading.Thread(target=rec.disconnect, name="abandoned recording", daemon=True)
    closing.start()
    closing.join(ABANDON_SECONDS)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1
