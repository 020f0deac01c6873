"""Interrupting `grasp-viewer run` with real signals (issue 12, case 6): Ctrl-C exits 130, and the results
file and the recording then hold exactly the same frames, wherever the signal lands; Ctrl-C during
start-up gives no traceback and leaves nothing; a killed process leaves a partial recording of its own
name whose completed frames can still be read, and compared (`diff X.rrd.<pid>-<token>.partial Y.rrd`)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli
from tests.helpers.paused_run import start, wait_until_paused
from tracker.io.mot import format_results

pytestmark = pytest.mark.slow

RERUN = Path(sys.executable).with_name("rerun")
PAUSE_AT = 7


def run_demo(tmp_path: Path, point: str, frame: int = PAUSE_AT) -> subprocess.Popen[bytes]:
    return start(tmp_path / "cache", point, frame, "run", "demo", "--out", tmp_path / "out", "--no-progress")


def interrupt(process: subprocess.Popen[bytes]) -> str:
    """Ctrl-C at the pause point; the run's stderr once it has ended with 130."""
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)  # closes stdin: the pause ends
    assert process.returncode == 130, err.decode()
    assert b"Traceback" not in err, err.decode()
    return err.decode()


def assert_outputs_agree(out: Path, frames: int) -> None:
    """The recording opens, verifies and holds frames 1..frames; the results file is exactly what the
    recording gives back; nothing else is left in the folder (no partial file, lock or temporary)."""
    assert sorted(p.name for p in out.iterdir()) == ["demo.txt", "demo__grasptrack.rrd"]
    recording = open_recording(out / "demo__grasptrack.rrd")
    assert recording.properties.status == "interrupted"
    assert recording.frames.tolist() == list(range(1, frames + 1))
    from_recording = format_results((r.frame, r.track_id, r.box) for r in recording.results())
    assert (out / "demo.txt").read_text() == from_recording
    verified = subprocess.run([str(RERUN), "rrd", "verify", str(out / "demo__grasptrack.rrd")], check=False)
    assert verified.returncode == 0


def test_ctrl_c_between_keeping_a_frame_and_recording_it_lands_after_the_frame(tmp_path: Path) -> None:
    process = run_demo(tmp_path, "recording")
    wait_until_paused(process)
    err = interrupt(process)
    assert f"interrupted after {PAUSE_AT} frames" in err
    assert_outputs_agree(tmp_path / "out", PAUSE_AT)


def test_ctrl_c_while_the_tracker_works_keeps_the_frames_before(tmp_path: Path) -> None:
    process = run_demo(tmp_path, "tracking")
    wait_until_paused(process)
    err = interrupt(process)
    assert f"interrupted after {PAUSE_AT - 1} frames" in err
    assert_outputs_agree(tmp_path / "out", PAUSE_AT - 1)


def test_ctrl_c_wherever_it_lands_leaves_outputs_that_agree(tmp_path: Path) -> None:
    """Let the run go on and signal it at once: the signal lands wherever the run is (perception,
    tracker, recording, a flush); the outputs agree all the same."""
    process = run_demo(tmp_path, "recording", frame=3)
    wait_until_paused(process)
    assert process.stdin is not None
    process.stdin.write(b"\n")
    process.stdin.flush()
    err = interrupt(process)  # 117 frames were left: the run cannot have ended first
    done = int(err.split("interrupted after ")[1].split()[0])
    assert done >= 3
    assert_outputs_agree(tmp_path / "out", done)


@pytest.mark.parametrize("point", ["import", "perception"])
def test_ctrl_c_during_start_up_gives_no_traceback_and_leaves_nothing(tmp_path: Path, point: str) -> None:
    process = run_demo(tmp_path, point)
    wait_until_paused(process)
    interrupt(process)
    out = tmp_path / "out"
    assert not out.exists() or list(out.iterdir()) == []


def test_a_killed_run_leaves_readable_frames_that_diff_compares(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    process = run_demo(tmp_path, "recording")
    wait_until_paused(process)
    process.kill()
    process.communicate(timeout=60)
    (partial,) = (tmp_path / "out").glob("*.partial")
    assert partial.name.startswith(f"demo__grasptrack.rrd.{process.pid}-")
    recording = open_recording(partial)
    assert not recording.complete and recording.notice
    assert recording.frames.tolist() == [1, 2, 3, 4, 5]  # 6 was still buffered, 7 not recorded
    first = int(recording.frames[0])
    assert recording.detections(first) is not None and recording.rgb(first) is not None

    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    complete = tmp_path / "complete"
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "5", "--out", complete, "--no-progress")
    assert code == 0, err
    legacy = partial.with_name("demo__grasptrack.rrd.partial")  # the fixed name older versions used
    for name in (partial, legacy):
        if name == legacy:
            partial.rename(legacy)
        code, out, err = run_cli(
            capsys, "diff", name, complete / "demo__grasptrack__frames-5.rrd", "--out", tmp_path
        )
        assert code == 0, err
        assert (tmp_path / "demo__grasptrack__vs__demo__grasptrack__frames-5.html").is_file()
        flat = " ".join(out.split())
        # The runs are named by their files (a 5-frame demo says so); the same frames 1..5.
        assert "demo__grasptrack vs demo__grasptrack__frames-5" in flat
        assert "assignments never diverge" in flat
