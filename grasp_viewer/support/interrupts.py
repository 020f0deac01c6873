"""Stopping a command: Ctrl-C, SIGTERM and SIGHUP all stop it as Ctrl-C does, at a safe point, with an exit
code that says which signal it was. held_interrupts() holds a stop signal that arrives while a block that
must complete runs (a tracked frame going into the results and the recording, a recording being closed)
and delivers it when the block ends.

Without it a KeyboardInterrupt lands wherever Python happens to be: between keeping a frame's results
rows and recording that frame (results and recording then disagree by a frame), or half-way through
sending a recording's buffers. Held, it lands between frames, where every output agrees.

stop_signals_handled() (around every command) makes SIGTERM (a `kill`, a service manager, a batch
system's time limit) and SIGHUP (the terminal closed) raise KeyboardInterrupt as Ctrl-C does, so every
command keeps what it keeps on Ctrl-C and removes its temporaries; a command stopped so exits with
stop_code(), 128 + the signal's number as a shell reports a process the signal ended: 130 for SIGINT,
143 for SIGTERM, 129 for SIGHUP. A signal the command was started with ignored (`nohup` ignores SIGHUP; a
script's background job has SIGINT ignored) stays ignored: the command keeps running, as the one who
started it asked.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType

INTERRUPTED = 130
"""The exit code of a command stopped by Ctrl-C (as a shell gives a process ended by SIGINT)."""

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that stop a command at a safe point (when not ignored)."""

_stopped_by: list[int] = []
"""The stop signals this process received, first first."""


def _stop(signum: int, frame: FrameType | None) -> None:
    """The handler of every stop signal: remember which, then stop as Ctrl-C does."""
    _stopped_by.append(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def stop_signals_handled() -> Iterator[None]:
    """Within the block, SIGINT, SIGTERM and SIGHUP stop the command as Ctrl-C does, each where it is not
    ignored (an inherited SIG_IGN is kept); the previous handlers come back afterwards. Main thread only."""
    _stopped_by.clear()
    previous = {}
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers (a command run from a thread keeps Python's)
        return
    for signum in STOP_SIGNALS:
        current = signal.getsignal(signum)
        # SIGINT: Python's own handler, installed only where SIGINT was not ignored; the others: the default.
        if current is signal.default_int_handler or current == signal.SIG_DFL:
            previous[signum] = signal.signal(signum, _stop)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def stop_code() -> int:
    """The exit code of a command that was stopped: 128 + the first stop signal it received (130 when it
    stopped on a KeyboardInterrupt of its own, Ctrl-C at a prompt)."""
    return 128 + _stopped_by[0] if _stopped_by else INTERRUPTED


def stop_name() -> str:
    """What stopped the command, for a message: "Ctrl-C", "SIGTERM" or "SIGHUP"."""
    if not _stopped_by or _stopped_by[0] == signal.SIGINT:
        return "Ctrl-C"
    return signal.Signals(_stopped_by[0]).name


@contextlib.contextmanager
def said_when_stopped(what: str) -> Iterator[None]:
    """A stop within the block says on stderr what it left (`what`, e.g. "no table written") and goes on
    as the KeyboardInterrupt it is: for commands that keep nothing of work stopped half-way."""
    try:
        yield
    except KeyboardInterrupt:
        print(f"grasp-viewer: stopped by {stop_name()}; {what}", file=sys.stderr)
        raise


@contextlib.contextmanager
def held_interrupts() -> Iterator[None]:
    """Run the block with the stop signals held; one that came meanwhile goes to its previous handler once
    the block completes (which raises KeyboardInterrupt there; an exception from the block goes on as it
    is). Outside the main thread, or for a signal without a Python handler (ignored, as in a background
    job), the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set signal handlers; it also is the only one signals reach
        return
    previous: dict[int, Callable[[int, FrameType | None], object]] = {}
    received: list[tuple[int, FrameType | None]] = []
    for signum in STOP_SIGNALS:
        handler = signal.getsignal(signum)
        if callable(handler):
            previous[signum] = handler
            signal.signal(signum, lambda number, frame: received.append((number, frame)))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if received:
        signum, frame = received[0]
        previous[signum](signum, frame)
