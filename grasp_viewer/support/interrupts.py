"""Ctrl-C: the exit code of an interrupted command, and an interrupt at a safe point. held_interrupts()
holds a SIGINT that arrives while a block that must complete runs (a tracked frame going into the results
and the recording, a recording being closed) and delivers it when the block ends.

Without it a KeyboardInterrupt lands wherever Python happens to be: between keeping a frame's results
rows and recording that frame (results and recording then disagree by a frame), or half-way through
sending a recording's buffers. Held, it lands between frames, where every output agrees.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

INTERRUPTED = 130
"""The exit code of a command stopped by Ctrl-C (as a shell gives a process ended by SIGINT)."""


@contextlib.contextmanager
def held_interrupts() -> Iterator[None]:
    """Run the block with SIGINT held; a SIGINT that came meanwhile goes to the previous handler once the
    block completes (Python's own handler raises KeyboardInterrupt there; an exception from the block
    goes on as it is). Outside the main thread, or where SIGINT has no Python handler (ignored, as in a
    background job), the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set signal handlers; it also is the only one SIGINT reaches
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):
        yield
        return
    received: list[FrameType | None] = []
    signal.signal(signal.SIGINT, lambda _signum, frame: received.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        previous(signal.SIGINT, received[0])
