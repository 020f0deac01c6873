"""A recording on a disk that fills up (issue 25, item 6): Rerun's file sink stops and only logs it, so
the writer's flushes (grasp_viewer.recording.file_sink) turn a stopped sink into one line naming the
recording, and the writer leaves no partial file."""

from __future__ import annotations

from pathlib import Path

import pytest
import rerun as rr

from grasp_viewer.recording import file_sink
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.walkers import TracedRun, traced_run
from tracker.errors import InputError

STOPPED = "File-writer thread shut down prematurely"
TIMED_OUT = "Flush timed out - not all log messages were sent"


@pytest.fixture(scope="module")
def run() -> TracedRun:
    return traced_run(frames=6)


class Stream:
    """A recording stream whose flushes raise what Rerun raises, growing its file meanwhile or not."""

    def __init__(self, path: Path, errors: list[str], grow: bool = False) -> None:
        self.path, self.errors, self.grow = path, errors, grow

    def flush(self, timeout_sec: float) -> None:
        if self.grow:
            with self.path.open("ab") as out:
                out.write(b"x")
        if self.errors:
            raise RuntimeError(self.errors.pop(0))


def test_a_stopped_sink_is_one_line_naming_the_recording(tmp_path: Path) -> None:
    partial = tmp_path / "demo.rrd.123-0123abcd.partial"
    partial.write_bytes(b"")
    with pytest.raises(InputError) as error:
        file_sink.flush(Stream(partial, [TIMED_OUT, STOPPED]), partial)
    message = str(error.value)
    assert message.startswith(f"{tmp_path / 'demo.rrd'}: Rerun could not write the recording ({STOPPED}), ")
    assert "MiB left on its disk" in message and "\n" not in message


def test_a_flush_whose_file_stops_growing_counts_as_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(file_sink, "STALL_SECONDS", 3.0)
    partial = tmp_path / "demo.rrd"
    partial.write_bytes(b"")
    file_sink.flush(Stream(partial, [TIMED_OUT] * 10, grow=True), partial)  # slow, but writing: waits
    with pytest.raises(InputError, match="could not write the recording"):
        file_sink.flush(Stream(partial, [TIMED_OUT] * 10), partial)


def test_the_writer_leaves_nothing_when_its_sink_stops(
    run: TracedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    flushes: list[int] = []

    def failing(rec: rr.RecordingStream, path: Path) -> None:
        flushes.append(1)
        if len(flushes) > 1:  # the flush before the first frame works, the first send's does not
            raise InputError(f"{path}: Rerun could not write the recording ({STOPPED})")

    monkeypatch.setattr("grasp_viewer.recording.writer.flush", failing)
    monkeypatch.setattr("grasp_viewer.recording.columns.FLUSH_FRAMES", 2)
    target = tmp_path / "full.rrd"
    config = run.config.to_dict()
    writer = RecordingWriter(target, sequence=run.sequence, config=config, camera=run.camera)
    with pytest.raises(InputError, match=STOPPED), writer:
        for frame in run.frames:
            writer.log_frame(frame.index, frame.result.trace, image=frame.image, depth=frame.inputs.depth)
    assert list(tmp_path.iterdir()) == []
