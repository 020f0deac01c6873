"""The reader on recordings that did not end well, and on files that are not GRASPTrack recordings."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from grasp_viewer.recording import columns as recording_columns
from grasp_viewer.recording import properties as recording_properties
from grasp_viewer.recording.reader import open_recording
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.shared_data import REPO
from tests.helpers.walkers import TracedRun, traced_run
from tracker.errors import InputError

RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(scope="module", autouse=True)
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


@pytest.fixture(scope="module")
def run() -> TracedRun:
    return traced_run(frames=12)


def writer(run: TracedRun, path: Path) -> RecordingWriter:
    return RecordingWriter(path, sequence=run.sequence, config=run.config.to_dict(), camera=run.camera)


def log(writer: RecordingWriter, run: TracedRun, frames: int) -> None:
    for frame in run.frames[:frames]:
        writer.log_frame(
            frame.index,
            frame.result.trace,
            image=frame.image,
            depth=frame.inputs.depth,
            masks=frame.inputs.masks,
        )


def verifies(path: Path) -> bool:
    return (
        subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, check=False).returncode
        == 0
    )


def test_ctrl_c_inside_the_writer_leaves_a_recording_that_opens(run: TracedRun, tmp_path: Path) -> None:
    target = tmp_path / "interrupted.rrd"
    with pytest.raises(KeyboardInterrupt), writer(run, target) as rec:
        log(rec, run, 5)
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["interrupted.rrd"]  # no partial file left
    assert verifies(target)
    opened = open_recording(target)
    assert opened.complete and opened.properties.status == "interrupted"
    assert opened.frames.tolist() == [1, 2, 3, 4, 5]
    assert "interrupted after 5 frames" in opened.notice
    # KF series are flushed on close, so the last frame's state is there.
    track = run.frames[4].result.trace.tracks[0]
    np.testing.assert_array_equal(opened.track(5, track.track_id).state, track.state)


def test_an_error_inside_the_writer_leaves_no_file(run: TracedRun, tmp_path: Path) -> None:
    """A run that fails half-way (a truncated image, a full disk) leaves nothing half-written."""
    target = tmp_path / "failed.rrd"
    with pytest.raises(InputError), writer(run, target) as rec:
        log(rec, run, 3)
        raise InputError("frame 4: depth map has NaN rows")
    assert list(tmp_path.iterdir()) == []


def test_a_stop_raised_as_system_exit_publishes_what_was_done(run: TracedRun, tmp_path: Path) -> None:
    """SIGTERM turned into an exit (not an error) ends the recording as Ctrl-C does."""
    target = tmp_path / "stopped.rrd"
    with pytest.raises(SystemExit), writer(run, target) as rec:
        log(rec, run, 4)
        raise SystemExit(143)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stopped.rrd"]
    opened = open_recording(target)
    assert opened.properties.status == "interrupted" and opened.frames.tolist() == [1, 2, 3, 4]


def test_publishing_removes_the_partial_files_dead_writers_left_for_it(
    run: TracedRun, tmp_path: Path
) -> None:
    target = tmp_path / "again.rrd"
    finished = subprocess.run([sys.executable, "-c", "pass"], check=True)
    dead = finished.args and subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"again.rrd.{dead.pid}-0123abcd.partial"
    other = tmp_path / f"other.rrd.{dead.pid}-0123abcd.partial"  # another recording's: not ours to remove
    for path in (stale, other):
        path.write_bytes(b"what a killed writer left")
    live = writer(run, target)  # this process's own partial file, open: kept while it writes
    with writer(run, target) as rec:
        log(rec, run, 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["again.rrd", other.name, live.partial_path.name]
    )
    live.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["again.rrd", other.name])


@pytest.mark.parametrize("failure", [KeyboardInterrupt, RuntimeError])
def test_a_writer_stopped_before_its_first_frame_leaves_no_file(
    run: TracedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failure: type[BaseException]
) -> None:
    def fail(self: RecordingWriter) -> None:
        raise failure

    monkeypatch.setattr(RecordingWriter, "_log_static_scene", fail)
    with pytest.raises(failure):
        writer(run, tmp_path / "never.rrd")
    assert list(tmp_path.iterdir()) == []


CHILD = """
import sys, time
sys.path.insert(0, {repo!r})
from tests.helpers.walkers import traced_run
import grasp_viewer.recording.columns as recording_columns
import grasp_viewer.recording.writer as recording
# Buffers go out every 5 frames and never by time, so what a kill loses does not depend on the
# machine's speed: frames 11 and 12 are buffered, unsent, when the process dies.
recording_columns.FLUSH_FRAMES, recording_columns.FLUSH_SECONDS = 5, float("inf")
run = traced_run(frames={frames})
writer = recording.RecordingWriter(
    {path!r}, sequence=run.sequence, config=run.config.to_dict(), camera=run.camera, mode="full"
)
for frame in run.frames:
    writer.log_frame(frame.index, frame.result.trace, image=frame.image, depth=frame.inputs.depth,
                     masks=frame.inputs.masks)
writer._rec.flush()  # what was sent is in the file (no waiting on Rerun's batcher)
print(writer.partial_path, flush=True)
time.sleep(60)
"""


def test_a_killed_writer_leaves_a_partial_file_whose_frames_can_be_read(
    run: TracedRun, tmp_path: Path
) -> None:
    target = tmp_path / "killed.rrd"
    script = textwrap.dedent(CHILD).format(repo=str(REPO), frames=len(run.frames), path=str(target))
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout is not None
        partial = Path(child.stdout.readline().strip())
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    assert partial.name.startswith(f"killed.rrd.{child.pid}-") and partial.name.endswith(".partial")
    assert not target.exists() and partial.is_file()
    opened = open_recording(partial)
    assert not opened.complete and opened.properties.status == "killed"
    assert "no footer" in opened.notice
    frames = opened.frames.tolist()
    assert frames == list(range(1, 11))
    last = run.frames[frames[-1] - 1].result.trace
    stage = last.stage("high")
    np.testing.assert_array_equal(opened.stage(frames[-1], "high").cues["voxel_iou"], stage.cues["voxel_iou"])
    track = last.tracks[0]
    np.testing.assert_array_equal(opened.points(frames[-1], track.track_id), track.cloud)
    assert opened.depth(frames[-1]) is not None
    np.testing.assert_array_equal(opened.track(frames[-1], track.track_id).state, track.state)
    # Frames after the last flush are lost (at most FLUSH_FRAMES or FLUSH_SECONDS of a run), never
    # half-listed.
    assert len(frames) < len(run.frames)


def foreign_recording(path: Path, application_id: str) -> Path:
    rec = rr.RecordingStream(application_id, recording_id="other")
    rec.save(path)
    rec.set_time("frame", sequence=1)
    rec.log("/points", rr.Points3D(np.zeros((3, 3), np.float32)))
    rec.disconnect()
    return path


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("notes.rrd", b"hello, this is text\n", "not a readable Rerun recording"),
        ("empty.rrd", b"", "not a readable Rerun recording"),
        (
            "random.rrd",
            bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8)),
            "not a readable",
        ),
    ],
)
def test_files_that_are_not_recordings(tmp_path: Path, name: str, content: bytes, message: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError, match=message) as error:
        open_recording(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def read_everything(path: Path) -> None:
    recording = open_recording(path)
    recording.events()
    recording.results()
    for frame in recording.frames:
        recording.rgb(frame), recording.depth(frame), recording.masks(frame)
        for span in recording.tracks:
            recording.points(frame, span.track_id)


def test_a_corrupted_recording_is_one_line(run: TracedRun, tmp_path: Path) -> None:
    good = tmp_path / "good.rrd"
    with writer(run, good) as rec:
        log(rec, run, 3)
    read_everything(good)
    data = bytearray(good.read_bytes())
    # Zero the middle third: LZ4 frames of the images there no longer decode.
    data[len(data) // 3 : 2 * len(data) // 3] = bytes(2 * len(data) // 3 - len(data) // 3)
    corrupted = tmp_path / "corrupted.rrd"
    corrupted.write_bytes(data)
    with pytest.raises(InputError, match=r"corrupt|not a readable") as error:
        read_everything(corrupted)
    assert str(corrupted) in str(error.value) and "\n" not in str(error.value)


def test_a_damaged_tail_loses_only_the_frames_after_the_last_complete_message(
    run: TracedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What a kill or a full disk leaves: the file ends inside a message. Every frame sent before it is
    read (issue 25, item 5: rerun 0.41 called the whole file not a readable recording)."""
    monkeypatch.setattr(recording_columns, "FLUSH_FRAMES", 1)  # each frame in messages of its own
    whole = tmp_path / "whole.rrd"
    with writer(run, whole) as rec:
        log(rec, run, 8)
    data = whole.read_bytes()
    for kept in (0.5, 0.7, 0.9):
        damaged = tmp_path / f"damaged-{kept}.rrd.12345-0123abcd.partial"
        damaged.write_bytes(data[: int(len(data) * kept)])
        opened = open_recording(damaged)
        assert not opened.complete and "no footer" in opened.notice
        frames = opened.frames.tolist()
        assert frames == list(range(1, len(frames) + 1)) and len(frames) >= 3, frames
        read_everything(damaged)
        last = run.frames[frames[-1] - 1].result.trace
        np.testing.assert_array_equal(
            opened.stage(frames[-1], "high").cues["iou2d"], last.stage("high").cues["iou2d"]
        )
        # Images go through Rerun's batcher, flushed before the rows that list their frames.
        for frame in frames:
            np.testing.assert_array_equal(opened.masks(frame), open_recording(whole).masks(frame))
            assert opened.rgb(frame) is not None and opened.depth(frame) is not None


def test_missing_file_and_folder(tmp_path: Path) -> None:
    for path in (tmp_path / "missing.rrd", tmp_path):
        with pytest.raises(InputError, match="no such recording file"):
            open_recording(path)


def test_a_recording_from_another_application(tmp_path: Path) -> None:
    path = foreign_recording(tmp_path / "robot.rrd", "robot_arm")
    with pytest.raises(InputError, match="application 'robot_arm', not 'grasptrack'"):
        open_recording(path)


def test_a_grasptrack_recording_from_another_tool(tmp_path: Path) -> None:
    path = foreign_recording(tmp_path / "other_tool.rrd", "grasptrack")
    with pytest.raises(InputError, match="not written by grasp-viewer"):
        open_recording(path)


def test_a_recording_of_another_layout_version(
    run: TracedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "future.rrd"
    monkeypatch.setattr(recording_properties, "LAYOUT_VERSION", 99)
    with writer(run, path) as rec:
        log(rec, run, 2)
    monkeypatch.undo()
    with pytest.raises(InputError, match="layout version 99 is not one this grasp-viewer reads"):
        open_recording(path)
