"""Interrupting `grasp-viewer run`: Ctrl-C keeps a recording that opens and the results done so far; a
killed process leaves a .partial recording whose completed frames can still be read."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from grasp_viewer.reader import open_recording
from tracker.io.mot import read_results

pytestmark = pytest.mark.slow


def start_run(tmp_path: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "GRASP_CACHE_DIR": str(tmp_path / "cache"), "RERUN_ANALYTICS": "0"}
    command = [
        sys.executable,
        "-m",
        "grasp_viewer.cli",
        "run",
        "demo",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def wait_for_frames(partial: Path, process: subprocess.Popen[bytes], timeout_s: float = 90.0) -> None:
    """Until the recording holds a few frames (the writer flushes about once a second)."""
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        if process.poll() is not None:
            pytest.fail(f"run ended early: {process.stderr.read().decode()}")
        if partial.is_file() and partial.stat().st_size > 2_000_000:
            return
        time.sleep(0.2)
    pytest.fail("the recording did not grow")


def test_ctrl_c_keeps_a_recording_that_opens_and_the_results_done(tmp_path: Path) -> None:
    process = start_run(tmp_path)
    wait_for_frames(tmp_path / "demo__grasptrack.rrd.partial", process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err.decode()
    assert b"interrupted after" in err
    recording = open_recording(tmp_path / "demo__grasptrack.rrd")
    assert recording.properties.status == "interrupted"
    frames = recording.frames
    results = read_results(tmp_path / "demo.txt")
    # Every tracked frame is in the results; Ctrl-C while a frame was being recorded leaves that one
    # frame out of the recording.
    assert 0 < frames.size < 120 and frames.max() <= results.frames.max() <= frames.max() + 1
    assert not (tmp_path / "demo__grasptrack.rrd.partial").exists()


def test_a_killed_run_leaves_readable_frames(tmp_path: Path) -> None:
    process = start_run(tmp_path)
    partial = tmp_path / "demo__grasptrack.rrd.partial"
    wait_for_frames(partial, process)
    process.kill()
    process.communicate(timeout=30)
    recording = open_recording(partial)
    assert not recording.complete and recording.notice
    assert recording.frames.size > 0
    first = int(recording.frames[0])
    assert recording.detections(first) is not None and recording.rgb(first) is not None
