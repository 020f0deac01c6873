"""A real `grasp-viewer` process that stops at a chosen point and says so, for tests that act on it there
(Ctrl-C, a kill, a second run on the same output). Where it waits never depends on the machine's speed:
the test reads "paused", acts, and lets it go on by closing (or writing a line to) its stdin.

Pause points:
- "import": while the CLI is still being imported (the `run` command's module is being found);
- "perception": in the run service, its outputs claimed, before the perception is built;
- "tracking": before the tracker updates on the N-th frame (frames 1..N-1 are in every output);
- "recording": frame N tracked and its results rows kept, before it goes into the recording: inside the
  frame's commit, where Ctrl-C is held until the frame is in every output.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

SCRIPT = """
import os
import signal
import sys

# Ctrl-C as in a terminal: a test runner started in the background (`cmd &` in a script, as CI or a
# load test may do) passes SIGINT on ignored, and Python then installs no KeyboardInterrupt handler.
# start(..., sigint_ignored=True) keeps it ignored, as such a parent would pass it on.
if os.environ.get("PAUSED_RUN_SIGINT") != "ignored":
    signal.signal(signal.SIGINT, signal.default_int_handler)
point, frame = sys.argv[1], int(sys.argv[2])
sys.argv = ["grasp-viewer", *sys.argv[3:]]


def pause():
    print("paused", flush=True)
    sys.stdin.readline()


if point == "import":
    import importlib.abc

    class PauseAtImport(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "grasp_viewer.commands.run":
                sys.meta_path.remove(self)
                pause()
            return None

    sys.meta_path.insert(0, PauseAtImport())
else:
    import grasp_viewer.recording.columns as recording_columns
    import grasp_viewer.recording.writer as recording
    import grasp_viewer.run.service as runs
    from tracker.grasptrack import GraspTracker

    # Buffers go out by count, never by time: what a kill loses does not depend on the machine's load.
    recording_columns.FLUSH_FRAMES, recording_columns.FLUSH_SECONDS = 5, float("inf")
    if point == "perception":
        build = runs.build_perception

        def pausing_build(*args, **kwargs):
            pause()
            return build(*args, **kwargs)

        runs.build_perception = pausing_build
    elif point == "tracking":
        update, calls = GraspTracker.update, []

        def pausing_update(self, inputs):
            calls.append(1)
            if len(calls) == frame:
                pause()
            return update(self, inputs)

        GraspTracker.update = pausing_update
    elif point == "recording":
        log_frame = recording.RecordingWriter.log_frame

        def pausing_log_frame(self, frame_index, *args, **kwargs):
            if frame_index == frame:
                self._rec.flush()  # frames 1..5 are in the file now, for a kill
                pause()
            log_frame(self, frame_index, *args, **kwargs)

        recording.RecordingWriter.log_frame = pausing_log_frame
    else:
        raise SystemExit(f"unknown pause point {point}")

from grasp_viewer.__main__ import main

main()
"""


def start(
    cache: Path, point: str, frame: int, *args: str | Path, ignored: tuple[int, ...] = ()
) -> subprocess.Popen[bytes]:
    """`grasp-viewer ARGS` in a new process that pauses at `point` (see the module docstring).

    ignored: signals it starts with ignored, as a parent that ignores them passes them on (a script's
    background job has SIGINT ignored, `nohup` SIGHUP); SIGINT is otherwise as in a terminal."""
    env = {**os.environ, "GRASP_CACHE_DIR": str(cache), "RERUN_ANALYTICS": "0"}
    if signal.SIGINT in ignored:
        env["PAUSED_RUN_SIGINT"] = "ignored"
    command = [sys.executable, "-c", SCRIPT, point, str(frame), *map(str, args)]
    return subprocess.Popen(
        command,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=ignoring(ignored),
    )


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def ignoring(signals: tuple[int, ...]) -> Callable[[], None]:
    """What a child runs before the command: the stop signals at their defaults, whatever the tests
    inherited (under `nohup` SIGHUP is ignored, and a command keeps an ignored signal ignored), then
    `signals` ignored."""

    def ignore() -> None:
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_DFL)
        for signum in signals:
            signal.signal(signum, signal.SIG_IGN)

    return ignore


def wait_until_paused(process: subprocess.Popen[bytes]) -> None:
    """Until the process is at its pause point and waits (no deadline: it says when it is there)."""
    assert process.stdout is not None
    line = process.stdout.readline()
    if line.strip() != b"paused":
        process.kill()
        pytest.fail(f"the run did not pause: {line!r} {process.communicate(timeout=60)[1].decode()}")
