"""TCP ports on 127.0.0.1 for the servers a command starts: a free one, or the one asked for, checked
before anything says it is serving (a busy or impossible port is one line naming the flag)."""

from __future__ import annotations

import contextlib
import errno
import socket

from tracker.errors import InputError

DEFAULT_REPORT_PORT = 8765
"""The served report's port when none is asked for (a free one when it is taken)."""

LOCALHOST = "127.0.0.1"
MAX_PORT = 65535


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((LOCALHOST, 0))
        return int(probe.getsockname()[1])


def _bindable(port: int) -> OSError | None:
    """None when 127.0.0.1:port can be bound now, else why not."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # As a server binds it (SO_REUSEADDR), so a port in TIME_WAIT after a previous run counts as free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((LOCALHOST, port))
        except OSError as error:
            return error
    return None


def chosen_port(flag: str, asked: int | None, preferred: int) -> int:
    """The port a server of `flag` listens on: `asked` when given (0: a free one), else `preferred` when
    free, else a free one. InputError naming the flag for a port outside 0..65535 or one in use."""
    if asked is None:
        return preferred if _bindable(preferred) is None else free_port()
    if not 0 <= asked <= MAX_PORT:
        raise InputError(f"{flag} {asked}: not a TCP port (0 to {MAX_PORT}; 0 picks a free one)")
    if asked == 0:
        return free_port()
    problem = _bindable(asked)
    if problem is not None:
        why = "in use" if problem.errno == errno.EADDRINUSE else (problem.strerror or str(problem))
        raise InputError(f"{flag} {asked}: cannot listen on {LOCALHOST}:{asked} ({why}); 0 picks a free port")
    return asked


def answers(port: int) -> bool:
    """Whether something accepts connections on 127.0.0.1:port."""
    with contextlib.suppress(OSError), socket.create_connection((LOCALHOST, port), timeout=0.5):
        return True
    return False
