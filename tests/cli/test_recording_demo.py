"""`grasp-viewer run demo` read back through reader.py: every frame holds depth, masks, clouds, voxels,
covariances and cost matrices, and they equal the FrameTrace the tracker produces (frame 37 in detail)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from tests.helpers.cli import run_cli
from tracker.config import GRASPTRACK
from tracker.grasptrack import GraspTracker
from tracker.io.sources import open_sequences
from tracker.trace import FrameTrace

FRAMES = 40


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Recording, dict[int, FrameTrace]]:
    out = tmp_path_factory.mktemp("demo")
    patch = pytest.MonkeyPatch()
    patch.setenv("GRASP_CACHE_DIR", str(out / "cache"))
    from grasp_viewer.cli import main

    try:
        # full: every cloud point, to compare with the trace (compact's display clouds are decimated).
        main(["run", "demo", "--frames", str(FRAMES), "--out", str(out), "--no-progress", "--record", "full"])
    except SystemExit as exit_:
        assert exit_.code in (0, None)
    # The same run again in memory, on the perception the CLI cached: the tracker is deterministic.
    sequence = open_sequences("demo", frames=FRAMES)[0]
    perception = build_perception(sequence, PerceptionChoice(), GRASPTRACK)
    tracker = GraspTracker(GRASPTRACK, trace=True)
    traces = {frame.index: tracker.update(frame.inputs()).trace for frame in perception.frames(sequence)}
    patch.undo()
    return open_recording(out / f"demo__grasptrack__frames-{FRAMES}.rrd"), traces


def test_every_frame_has_depth_masks_clouds_voxels_covariances_and_matrices(demo) -> None:
    recording, traces = demo
    assert recording.frames.tolist() == list(range(1, FRAMES + 1))
    for frame in range(2, FRAMES + 1):
        trace = traces[frame]
        assert recording.depth(frame) is not None and recording.masks(frame) is not None
        assert recording.rgb(frame) is not None
        for track in trace.tracks:
            assert recording.covariance(frame, track.track_id) is not None
            if track.cloud.shape[0]:
                assert recording.points(frame, track.track_id) is not None
                assert recording.voxels(frame, track.track_id) is not None
        for stage in trace.stages:
            assert set(recording.stage(frame, stage.name).cues) == set(stage.cues), (frame, stage.name)


def test_frame_37_equals_the_trace(demo) -> None:
    recording, traces = demo
    trace = traces[37]
    stage = trace.stage("high")
    read = recording.stage(37, "high")
    np.testing.assert_array_equal(read.cues["voxel_iou"], stage.cues["voxel_iou"])
    np.testing.assert_array_equal(read.det_rows, stage.det_rows)
    np.testing.assert_array_equal(read.track_ids, stage.track_ids)
    np.testing.assert_array_equal(read.matches, stage.matches)
    for track in trace.tracks:
        state = recording.track(37, track.track_id)
        np.testing.assert_array_equal(state.state, track.state)
        np.testing.assert_array_equal(state.covariance, track.covariance)
        assert state.noise_scale == track.noise_scale
        if track.cloud.shape[0]:
            np.testing.assert_array_equal(recording.points(37, track.track_id), track.cloud)
    depth = recording.depth(37)
    assert depth.shape == (540, 960) and np.nanmax(depth) > 5.0


def test_the_results_read_back_equal_the_trace_outputs(demo) -> None:
    recording, traces = demo
    rows = recording.results()
    for frame, trace in traces.items():
        mine = sorted((r.track_id, tuple(np.round(r.box, 6))) for r in rows if r.frame == frame)
        theirs = sorted((int(o[4]), tuple(np.round(o[:4], 6))) for o in trace.outputs)
        assert mine == theirs, frame


@pytest.mark.slow
def test_diff_demo_voxel_iou_makes_fewer_id_switches(capsys, tmp_path: Path, monkeypatch) -> None:
    """The product's claim on its own demo: depth-separated crossings fool 2D IoU, not voxel IoU."""
    import json

    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    code, _, err = run_cli(
        capsys,
        "diff",
        "demo",
        "--record",
        "off",
        "--json",
        tmp_path / "d.json",
        "--out",
        tmp_path,
        "--no-progress",
    )
    assert code == 0, err
    runs = json.loads((tmp_path / "d.json").read_text())["runs"]
    assert runs["voxel"]["idsw"] < runs["iou2d"]["idsw"]
