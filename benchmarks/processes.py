"""Whole commands timed from outside, as a user runs them: wall seconds, CPU seconds and peak memory.

Shared by the benchmarks that run `grasp-viewer` commands in processes of their own (a command's
start-up, its imports and its evaluation are part of what a user waits for).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

CHILD = "--child"
"""First argument of a benchmark script started as its own measured child (child_command)."""


def child_command(script: str, arguments: Sequence[str]) -> list[str]:
    """The command that runs `script` as a child of itself: its main() calls ran_as_child first."""
    return [sys.executable, script, CHILD, *arguments]


def ran_as_child(child: Callable[[list[str]], None]) -> bool:
    """When this process is a child_command, run `child` on its arguments and return True."""
    if sys.argv[1:2] != [CHILD]:
        return False
    child(sys.argv[2:])
    return True


@dataclass(frozen=True)
class Measured:
    wall_s: float
    cpu_s: float
    """User + system seconds of the process and of the children it waited for."""
    peak_mib: float
    """The largest resident set of the process or of any child it waited for (a viewer it spawned)."""
    output: str
    """What it printed (stdout and stderr together)."""


def measured(
    command: Sequence[str],
    log: Path,
    env: Mapping[str, str] | None = None,
    cpus: set[int] | None = None,
    what: str = "",
) -> Measured:
    """Run `command` to its end with its output in `log`; SystemExit naming `what` if it fails. cpus:
    the processors it may run on (its affinity, which its threads and children inherit)."""
    setup: Callable[[], None] | None = None if cpus is None else lambda: os.sched_setaffinity(0, cpus)
    environment = {**os.environ, "RERUN_ANALYTICS": "0", **(env or {})}
    log.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with log.open("w") as handle:
        process = subprocess.Popen(
            list(command), stdout=handle, stderr=subprocess.STDOUT, env=environment, preexec_fn=setup
        )
        # wait4, not wait: it returns the process's own resource use (its reaped children included).
        _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - started
    output = log.read_text()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{what or command[0]} failed (log: {log}):\n{output[-3000:]}")
    # ru_maxrss is in KiB on Linux.
    return Measured(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, output)
