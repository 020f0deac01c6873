"""Recordings written by this project on rerun-sdk 0.41 (tests/fixtures/rerun-0.41, made with
`grasp-viewer run demo --frames 2`, `run demo --frames 3 --record light` and `diff demo --frames 3
--record light` before the upgrade) still open, read and replay on the installed Rerun, as they are and
migrated with `rerun rrd migrate`; the viewer is given a migrated copy and the file is left as it was."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.viewer.migration import for_this_viewer, needs_migration
from grasp_viewer.viewer.rerun_processes import rerun_processes
from tests.helpers.cli import run_cli
from tests.helpers.processes import HAS_VULKAN

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "rerun-0.41"
FULL = FIXTURES / "demo__grasptrack-full-2-frames.rrd"
LIGHT = FIXTURES / "demo__grasptrack-light-3-frames.rrd"
SIDE_BY_SIDE = FIXTURES / "demo__diff-light-3-frames.rrd"
RESULTS = {FULL: FIXTURES / "demo-full-2-frames.txt", LIGHT: FIXTURES / "demo-light-3-frames.txt"}
RERUN = Path(sys.executable).with_name("rerun")


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_fixtures_are_small_recordings_of_rerun_0_41() -> None:
    for path in (FULL, LIGHT, SIDE_BY_SIDE):
        assert path.stat().st_size < 1.5 * 2**20
        assert open_recording(path).properties.versions["rerun_sdk"] == "0.41.0"


def assert_reads_whole(recording: Recording, frames: int, mode: str) -> None:
    assert recording.complete and recording.notice is None
    assert recording.properties.mode == mode
    assert recording.frames.tolist() == list(range(1, frames + 1))
    last = recording.trace(frames)
    assert last is not None and last.tracks and [s.name for s in last.stages][:1] == ["high"]
    high = last.stages[0]
    assert high.cues["iou2d"].shape == (high.det_rows.size, high.track_ids.size)
    assert recording.events(["birth"]) and recording.track_series(last.tracks[0].track_id) is not None
    if mode == "full":
        assert recording.rgb(frames).shape == (540, 960, 3)
        assert recording.depth(frames).shape == recording.masks(frames).shape == (540, 960)
        assert recording.points(frames, last.tracks[0].track_id).shape[1] == 3
    else:
        assert recording.rgb(frames) is None and recording.points(frames, last.tracks[0].track_id) is None


def test_0_41_recordings_read_whole() -> None:
    assert_reads_whole(open_recording(FULL), 2, "full")
    assert_reads_whole(open_recording(LIGHT), 3, "light")
    for run in ("iou2d", "voxel"):
        recording = open_recording(SIDE_BY_SIDE, run=run)
        assert recording.runs == ("iou2d", "voxel") and recording.properties.config["association"] == run
        assert_reads_whole(recording, 3, "light")


@pytest.mark.parametrize("path", [FULL, LIGHT])
def test_0_41_recordings_replay(capsys: pytest.CaptureFixture[str], tmp_path: Path, path: Path) -> None:
    code, out, err = run_cli(capsys, "replay", path)
    assert code == 0 and "status complete" in out.replace("\n", " "), err
    code, out, err = run_cli(capsys, "replay", path, "--frame", 2)
    assert code == 0 and "high / iou2d" in out, err
    exported = tmp_path / "results.txt"
    code, _, err = run_cli(capsys, "replay", path, "--export", exported)
    assert code == 0, err
    assert exported.read_text() == RESULTS[path].read_text()  # what the 0.41 run wrote beside it


def test_rerun_rrd_migrate_keeps_everything_the_reader_reads(tmp_path: Path) -> None:
    copy = tmp_path / FULL.name
    shutil.copyfile(FULL, copy)
    subprocess.run([str(RERUN), "rrd", "migrate", str(copy)], check=True, capture_output=True)
    old, new = open_recording(FULL), open_recording(copy)
    assert new.frames.tolist() == old.frames.tolist()
    assert [(r.frame, r.track_id, r.box.tolist(), r.score) for r in new.results()] == [
        (r.frame, r.track_id, r.box.tolist(), r.score) for r in old.results()
    ]
    for frame in old.frames:
        for stage in old.stage_names(frame):
            for cue, values in old.stage(frame, stage).cues.items():
                np.testing.assert_array_equal(new.stage(frame, stage).cues[cue], values)
        np.testing.assert_array_equal(new.masks(frame), old.masks(frame))
        np.testing.assert_array_equal(new.rgb(frame), old.rgb(frame))


def test_the_viewer_gets_a_migrated_copy_and_the_file_is_left_as_it_was() -> None:
    before = digest(SIDE_BY_SIDE)
    assert needs_migration(SIDE_BY_SIDE) == "0.41.0"
    with rerun_processes() as processes:
        copy = for_this_viewer(SIDE_BY_SIDE, processes)
        assert copy != SIDE_BY_SIDE and copy.is_relative_to(processes.folder)
        assert sorted(p.name for p in copy.parent.iterdir()) == [SIDE_BY_SIDE.name]  # no .backup.rrd
        migrated = open_recording(copy, run="voxel")
        assert migrated.frames.tolist() == [1, 2, 3]
    assert digest(SIDE_BY_SIDE) == before and not copy.exists()


@pytest.mark.slow
@pytest.mark.skipif(not HAS_VULKAN, reason="no Vulkan driver (apt-get install mesa-vulkan-drivers)")
def test_the_viewer_shows_a_0_41_side_by_side_recording(tmp_path: Path) -> None:
    from PIL import Image

    target = tmp_path / "old.png"
    command = [sys.executable, "-m", "grasp_viewer", "view", str(SIDE_BY_SIDE), "--frame", "2"]
    command += ["--screenshot", str(target)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    assert Image.open(target).size == (1920, 1080)
