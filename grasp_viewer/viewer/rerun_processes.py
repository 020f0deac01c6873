"""The Rerun processes a command starts (a catalog server, the web viewer, a headless viewer), all from the
`rerun` binary of the installed rerun-sdk, and none of them outliving the command:

- they run in a temporary folder of the command's (`grasp-serve-*`), removed when it ends, which also
  holds their output (the last line of a process that fails early is its one-line error) and settings
  folders of their own in which Rerun's analytics are off: the web viewer's page takes its analytics
  mode from the server that serves it, and that server reads it from its settings, not from
  RERUN_ANALYTICS; the user's own settings are neither read nor changed;
- they are stopped when the block ends (SIGTERM, then SIGKILL after STOP_SECONDS), on an error, Ctrl-C
  or StopSignal as on a normal end, and the kernel kills them if the command itself dies
  (PR_SET_PDEATHSIG), so a killed command leaves no server on its ports.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import signal
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from grasp_viewer.viewer.links import rerun_binary
from tracker.errors import InputError

TEMPORARY_PREFIX = "grasp-serve-"
STOP_SECONDS = 10.0
_PR_SET_PDEATHSIG = 1
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_TIMESTAMP = re.compile(r"^\d{4}-\d\d-\d\dT\S+\s+")
_BACKTRACE = re.compile(r"^(\d+: |at |stack backtrace|note: )")


def die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the process that started it ends (Linux)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


class RerunProcesses:
    """Rerun processes started in one temporary folder; see the module docstring."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.rerun = rerun_binary()
        self._started: list[tuple[str, subprocess.Popen, Path]] = []
        for part in ("runtime", "tmp"):
            (folder / part).mkdir(mode=0o700)
        self._environment = {
            **os.environ,
            "XDG_CONFIG_HOME": str(folder / "config"),
            "XDG_DATA_HOME": str(folder / "data"),
            "XDG_RUNTIME_DIR": str(folder / "runtime"),  # else the viewer's windowing layer complains
            "TMPDIR": str(folder / "tmp"),  # what a process that panics leaves there goes with the folder
        }
        # Writes a valid settings file with analytics off into the private settings folder.
        subprocess.run(
            [str(self.rerun), "analytics", "disable"],
            env=self._environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            timeout=60,
            check=False,
        )

    def run(self, arguments: Sequence[str]) -> subprocess.CompletedProcess[str]:
        """`rerun ARGUMENTS` to its end (a tool such as `rrd migrate`), its output as text."""
        command = [str(self.rerun), *arguments]
        return subprocess.run(
            command,
            env=self._environment,
            cwd=self.folder,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            check=False,
        )

    def start(self, name: str, arguments: Sequence[str]) -> subprocess.Popen:
        """Start `rerun ARGUMENTS`; `name` says what it is in an error."""
        log = self.folder / f"{name}.log"
        with log.open("wb") as output:
            process = subprocess.Popen(
                [str(self.rerun), *arguments],
                stdin=subprocess.DEVNULL,
                stdout=output,
                stderr=subprocess.STDOUT,
                env=self._environment,
                cwd=self.folder,
                preexec_fn=die_with_parent,
            )
        self._started.append((name, process, log))
        return process

    def stopped(self) -> str | None:
        """What the first process that has already ended said last, or None while all run."""
        for name, process, log in self._started:
            if process.poll() is not None:
                return f"the Rerun {name} stopped (exit code {process.returncode}): {last_line(log)}"
        return None

    def check(self) -> None:
        """InputError (stopped()) when a process has already ended."""
        problem = self.stopped()
        if problem is not None:
            raise InputError(problem)

    def stop(self) -> None:
        for _, process, _ in self._started:
            if process.poll() is None:
                process.terminate()
        for _, process, _ in self._started:
            try:
                process.wait(timeout=STOP_SECONDS)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self._started.clear()


def last_line(log: Path) -> str:
    """What a failed Rerun process said last in its log (last_words)."""
    try:
        return last_words(log.read_text(errors="replace"))
    except OSError:
        return "it printed nothing"


def last_words(output: str) -> str:
    """What a failed Rerun process said last: a panic's message (not its backtrace), else its last error,
    else its last line, without colour codes and time stamps."""
    lines = [_TIMESTAMP.sub("", _ANSI.sub("", line).strip()) for line in output.splitlines()]
    said = [line for line in lines if line and not _BACKTRACE.match(line)]
    for marks in (("panicked",), ("ERROR", "Error", "error:")):
        found = [line for line in said if any(mark in line for mark in marks)]
        if found:
            return found[-1]
    return said[-1] if said else "it printed nothing"


@contextlib.contextmanager
def rerun_processes() -> Iterator[RerunProcesses]:
    """A temporary folder for Rerun processes, the processes stopped and the folder removed at the end."""
    with tempfile.TemporaryDirectory(prefix=TEMPORARY_PREFIX) as folder:
        processes = RerunProcesses(Path(folder))
        try:
            yield processes
        finally:
            processes.stop()
