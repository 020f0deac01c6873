"""The diff's recordings: the side-by-side recording (each run readable back as written), and the diff of
two recordings, which must find what the diff of the traces found."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.reader import open_recording
from grasp_viewer.recording.side_by_side import DiffNote, write_side_by_side
from grasp_viewer.triage.service import diff_recordings
from tests.helpers.turnback import RUNS, record_scene, scene_comparison, traced_scene
from tracker.errors import InputError

RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("scene-recordings")
    return {name: record_scene(traced_scene()[name], folder / f"turnback__{name}.rrd") for name in RUNS}


@pytest.fixture(scope="module")
def side_by_side(recordings: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("side-by-side") / "turnback__diff.rrd"
    configs = {name: traced_scene()[name].config.to_dict() for name in RUNS}
    notes = [DiffNote(30, "only in iou2d: GT 1", "WARN")]
    write_side_by_side(path, recordings, configs=configs, with_images=True, notes=notes)
    return path


def test_the_side_by_side_recording_verifies_and_each_run_reads_back(side_by_side: Path) -> None:
    verified = subprocess.run(
        [str(RERUN), "rrd", "verify", str(side_by_side)], capture_output=True, check=False
    )
    assert verified.returncode == 0, verified.stderr
    assert not list(side_by_side.parent.glob("*.partial"))
    for name in RUNS:
        run = traced_scene()[name]
        rec = open_recording(side_by_side, run=name)
        assert rec.run == name and rec.runs == RUNS
        assert rec.properties.config["association"] == name and rec.properties.status == "complete"
        assert rec.frames.tolist() == [f.index for f in run.frames]
        frame = run.frames[29]
        for stage in frame.trace.stages:
            recorded = rec.stage(frame.index, stage.name)
            assert recorded is not None and list(recorded.cues) == list(stage.cues)
            for cue, matrix in stage.cues.items():
                np.testing.assert_array_equal(recorded.cues[cue], matrix)
        switches = [(e.frame, e.gt_id, e.prev_track_id, e.track_id) for e in rec.events(["id_switch"])]
        assert switches == [(s.frame, s.gt_id, s.prev_tracker_id, s.new_tracker_id) for s in run.switches]
        image = rec.rgb(frame.index)
        assert image is not None and image.shape == frame.image.shape
    # Without a run name the first run opens (so `view` and `replay` take the file as it is).
    assert open_recording(side_by_side).run == RUNS[0]
    with pytest.raises(InputError, match="no run 'other'"):
        open_recording(side_by_side, run="other")


def test_a_single_run_recording_has_no_runs_to_choose(recordings: dict[str, Path]) -> None:
    assert open_recording(recordings["voxel"]).runs == ()
    with pytest.raises(InputError, match="single run"):
        open_recording(recordings["voxel"], run="voxel")


def test_the_diff_of_two_recordings_finds_what_the_diff_of_the_traces_found(
    recordings: dict[str, Path],
) -> None:
    compared = diff_recordings(recordings["iou2d"], recordings["voxel"])
    diff, frames = compared.report, compared.frames
    traced = scene_comparison()
    assert list(diff.runs) == list(RUNS)
    for name in RUNS:
        got = [
            (e.frame, e.gt_id, e.prev_track_id, e.new_track_id, e.prev_match_frame)
            for e in diff.runs[name].events
        ]
        want = [
            (e.frame, e.gt_id, e.prev_track_id, e.new_track_id, e.prev_match_frame)
            for e in traced.runs[name].events
        ]
        assert got == want
        assert [e.key for e in diff.only_in[name]] == [e.key for e in traced.only_in[name]]
        for mine, theirs in zip(diff.runs[name].events, traced.runs[name].events, strict=True):
            assert (mine.stage, mine.det_row, mine.other_track_id) == (
                theirs.stage,
                theirs.det_row,
                theirs.other_track_id,
            )
            assert mine.chosen == theirs.chosen and mine.previous == theirs.previous
            assert mine.decision_rows == theirs.decision_rows
    # Where the assignments diverge does not depend on GT; only a switch's streak does.
    assert diff.divergence_frames == traced.divergence_frames
    assert diff.divergence_basis == "tracks" and traced.divergence_basis == "ground truth"
    view = frames.view("voxel", 30)
    assert view is not None and view.rgb is not None and view.masks is not None and view.depth is not None


def test_the_reports_frame_source_keeps_only_the_last_views(monkeypatch: pytest.MonkeyPatch) -> None:
    from grasp_viewer.recording.frame_view import RecordedFrames

    reads: list[int] = []
    monkeypatch.setattr(RecordedFrames, "_read", staticmethod(lambda _, frame: reads.append(frame) or frame))
    frames = RecordedFrames({"a": None}, kept=2)  # _read is replaced: no recording is opened
    for frame in (1, 1, 2, 1, 3, 2):
        assert frames.view("a", frame) == frame
    # 1 was used again before 3 came, so 2 was the one let go, and is read again.
    assert reads == [1, 2, 3, 2]
