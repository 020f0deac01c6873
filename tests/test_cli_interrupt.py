"""Interrupting `grasp-viewer run`: Ctrl-C keeps a recording that opens and the results done so far; a
killed process leaves a .partial recording whose completed frames can still be read."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.reader import open_recording
from tracker.io.mot import read_results

pytestmark = pytest.mark.slow


PAUSE_AT = 7
PAUSING_RUN = f"""
import signal
import sys

# Ctrl-C as in a terminal: a test runner started in the background (`cmd &` in a script, as CI or a
# load test may do) passes SIGINT on ignored, and Python then installs no KeyboardInterrupt handler.
signal.signal(signal.SIGINT, signal.default_int_handler)

import grasp_viewer.recording as recording
from grasp_viewer.cli import main

# The signal must land mid-run whatever the machine's load: the run pauses, its frames on disk, after
# recording frame {PAUSE_AT} until the test has sent it (frames 1..5 go out by count, never by time).
recording.FLUSH_FRAMES, recording.FLUSH_SECONDS = 5, float("inf")
log_frame = recording.RecordingWriter.log_frame

def pausing_log_frame(self, frame_index, *args, **kwargs):
    log_frame(self, frame_index, *args, **kwargs)
    if frame_index == {PAUSE_AT}:
        self._rec.flush()
        print("paused", flush=True)
        sys.stdin.readline()

recording.RecordingWriter.log_frame = pausing_log_frame
main(sys.argv[1:])
"""


def start_run(tmp_path: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "GRASP_CACHE_DIR": str(tmp_path / "cache"), "RERUN_ANALYTICS": "0"}
    command = [sys.executable, "-c", PAUSING_RUN, "run", "demo", "--out", str(tmp_path), "--no-progress"]
    return subprocess.Popen(
        command, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )


def wait_until_paused(process: subprocess.Popen[bytes]) -> None:
    """Until the run has recorded frame PAUSE_AT and waits (no deadline: it tells when it is there)."""
    assert process.stdout is not None
    line = process.stdout.readline()
    if line.strip() != b"paused":
        process.kill()
        pytest.fail(f"run did not pause: {line!r} {process.communicate(timeout=60)[1].decode()}")


def test_ctrl_c_keeps_a_recording_that_opens_and_the_results_done(tmp_path: Path) -> None:
    process = start_run(tmp_path)
    wait_until_paused(process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err.decode()
    assert f"interrupted after {PAUSE_AT} frames".encode() in err
    recording = open_recording(tmp_path / "demo__grasptrack.rrd")
    assert recording.properties.status == "interrupted"
    results = read_results(tmp_path / "demo.txt")
    # Every tracked frame is in the results and in the recording.
    assert recording.frames.tolist() == list(range(1, PAUSE_AT + 1))
    assert results.frames.max() == PAUSE_AT
    assert not list(tmp_path.glob("*.partial"))


def test_a_killed_run_leaves_readable_frames(tmp_path: Path) -> None:
    process = start_run(tmp_path)
    wait_until_paused(process)
    process.kill()
    process.communicate(timeout=30)
    (partial,) = tmp_path.glob("*.partial")
    assert partial.name.startswith(f"demo__grasptrack.rrd.{process.pid}-")  # a name of its own
    recording = open_recording(partial)
    assert not recording.complete and recording.notice
    assert recording.frames.tolist() == [1, 2, 3, 4, 5]  # 6 and 7 were still buffered
    first = int(recording.frames[0])
    assert recording.detections(first) is not None and recording.rgb(first) is not None
