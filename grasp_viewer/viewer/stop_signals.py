"""SIGTERM and SIGHUP while a command serves or shows a recording: raised in the main thread as StopSignal,
so that the `finally` blocks run as they do for Ctrl-C (the Rerun processes stopped, the temporary
folder removed) and the command exits 128 + the signal's number (143 for SIGTERM, 129 for SIGHUP), the
code a shell reports for a process that signal ended.

StopSignal is a SystemExit: nothing that catches Exception swallows it, and it ends the interpreter
with its code and no traceback wherever it propagates to.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class StopSignal(SystemExit):
    """A SIGTERM or SIGHUP received while stop_signals_raised() was active."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signum = signum


@contextlib.contextmanager
def stop_signals_raised() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise StopSignal (once: a second one during the clean-up is
    ignored, so it cannot cut the clean-up short). A signal the command inherited as ignored (SIGHUP
    under nohup) stays ignored. Outside the main thread the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    raised: list[int] = []

    def stop(signum: int, _frame: FrameType | None) -> None:
        if raised:
            return
        raised.append(signum)
        raise StopSignal(signum)

    for signum, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(signum, stop)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            # None: a handler not set from Python, which cannot be set back; the default is what it was.
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
