"""RecordingWriter round trips: a traced synthetic run written in full and light mode, read back through
reader.py, must equal the FrameTrace the tracker produced, frame by frame."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from scipy.spatial.transform import Rotation

from grasp_viewer.recording import columns as columns_module
from grasp_viewer.recording import writer as recording_module
from grasp_viewer.recording.arrow_tensor import tensor_column
from grasp_viewer.recording.layout import UNMATCHED_DETECTION_ID
from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.recording.scene_geometry import COVARIANCE_SIGMAS, strided_camera
from grasp_viewer.recording.writer import DepthStorage, RecordingWriter
from tests.helpers.walkers import SCENE_CONFIG, TracedRun, traced_run
from tracker.config import TrackerConfig
from tracker.decisions import decisions
from tracker.io.mot import format_results
from tracker.metrics import IdSwitchEvent
from tracker.trace import StageTrace
from tracker.voxels import voxel_indices

RERUN = Path(sys.executable).with_name("rerun")
METRICS = {"HOTA": 0.61, "IDSW": 3, "per_alpha": [0.5, 0.7], "note": None}
SWITCH = IdSwitchEvent(frame=12, gt_id=3, prev_tracker_id=2, new_tracker_id=5, prev_match_frame=11)


@pytest.fixture(scope="module", autouse=True)
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


@pytest.fixture(scope="module")
def run() -> TracedRun:
    # The walkers reappear from behind occluders and OCR recovers them: every kind of event is recorded.
    return traced_run(frames=30, config=SCENE_CONFIG)


def write(run: TracedRun, path: Path, mode: str = "full", evaluated: bool = True, **options) -> Path:
    with RecordingWriter(
        path,
        sequence=run.sequence,
        config=run.config.to_dict(),
        camera=run.camera,
        mode=mode,
        source="scenario:walkers",
        properties={"preset": "grasptrack", "variant": "max_age=8"},
        **options,
    ) as writer:
        for frame in run.frames:
            writer.log_frame(
                frame.index,
                frame.result.trace,
                image=frame.image,
                depth=frame.inputs.depth,
                masks=frame.inputs.masks,
            )
        if evaluated:
            writer.log_id_switches([SWITCH])
            writer.log_property("metrics", METRICS)
    return path


@pytest.fixture(scope="module")
def full(run: TracedRun, tmp_path_factory: pytest.TempPathFactory) -> Recording:
    return open_recording(write(run, tmp_path_factory.mktemp("full") / "walkers__grasptrack.rrd"))


@pytest.fixture(scope="module")
def light(run: TracedRun, tmp_path_factory: pytest.TempPathFactory) -> Recording:
    return open_recording(write(run, tmp_path_factory.mktemp("light") / "walkers__light.rrd", mode="light"))


def rrd_verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, check=False
    )


@pytest.mark.parametrize("which", ["full", "light"])
def test_rerun_verifies_the_file(which: str, request: pytest.FixtureRequest) -> None:
    recording: Recording = request.getfixturevalue(which)
    assert not list(recording.path.parent.glob("*.partial"))
    checked = rrd_verify(recording.path)
    assert checked.returncode == 0, checked.stderr


def test_properties_hold_config_sequence_versions_and_mode(run: TracedRun, full: Recording) -> None:
    props = full.properties
    assert props.config == run.config.to_dict()
    assert TrackerConfig.from_dict(props.config) == run.config
    assert props.sequence == run.sequence
    assert props.source == "scenario:walkers"
    assert props.camera == run.camera
    assert props.mode == "full" and props.depth_unit == "m"
    assert props.versions["rerun_sdk"] == rr.__version__
    assert {"grasp_viewer", "numpy", "python"} <= set(props.versions)
    assert props.run == {"preset": "grasptrack", "variant": "max_age=8"}
    assert full.logged_property("metrics") == METRICS and full.logged_property("absent") is None
    writer = RecordingWriter(full.path.with_name("x.rrd"), sequence=run.sequence, config={})
    with writer, pytest.raises(ValueError, match="reserved"):
        writer.log_property("config", {})


def test_every_frame_has_images_clouds_covariances_and_cost_matrices(run: TracedRun, full: Recording) -> None:
    assert full.frames.tolist() == [f.index for f in run.frames]
    for frame in run.frames:
        trace = frame.result.trace
        assert full.depth(frame.index) is not None
        assert full.masks(frame.index) is not None
        assert full.rgb(frame.index) is not None
        for track in trace.tracks:
            assert full.points(frame.index, track.track_id) is not None
            assert full.voxels(frame.index, track.track_id) is not None
            assert full.covariance(frame.index, track.track_id) is not None
        assert full.stage_names(frame.index) == [s.name for s in trace.stages]
        for stage in trace.stages:
            assert set(full.stage(frame.index, stage.name).cues) == set(stage.cues)


def assert_stages_equal(read: StageTrace, traced: StageTrace) -> None:
    assert read.name == traced.name and list(read.cues) == list(traced.cues)
    for cue, values in traced.cues.items():
        np.testing.assert_array_equal(read.cues[cue], values)
        assert read.cues[cue].dtype == np.float64
    for name in ("det_rows", "track_ids", "gate", "matches", "rejected"):
        np.testing.assert_array_equal(getattr(read, name), getattr(traced, name))
    assert read.shortcut == traced.shortcut and read.geometric_cue == traced.geometric_cue


def test_stages_equal_the_trace(run: TracedRun, full: Recording) -> None:
    voxel_frames = 0
    for frame in run.frames:
        for stage in frame.result.trace.stages:
            assert_stages_equal(full.stage(frame.index, stage.name), stage)
            voxel_frames += stage.cues["voxel_iou"].size > 0
    assert voxel_frames >= len(run.frames) - 1
    # A stage that did not run at a frame is not there (the BYTE stage runs at frames 12-15 only).
    assert full.stage(20, "low") is None


def test_voxel_iou_matrix_at_one_frame(run: TracedRun, full: Recording) -> None:
    stage = run.frames[19].result.trace.stage("high")
    read = full.stage(20, "high")
    matrix = read.cues["voxel_iou"]
    assert matrix.shape == (3, 3) and (matrix > 0.3).sum() == 3
    np.testing.assert_array_equal(matrix, stage.cues["voxel_iou"])
    assert read.det_rows.tolist() == stage.det_rows.tolist()
    assert read.track_ids.tolist() == stage.track_ids.tolist()


def test_a_frame_reads_back_as_its_trace_without_clouds(
    run: TracedRun, full: Recording, light: Recording
) -> None:
    for recording in (full, light):
        for frame in run.frames:
            traced, read = frame.result.trace, recording.trace(frame.index)
            assert read.frame_index == traced.frame_index and read.voxel_size == traced.voxel_size
            for name in ("boxes", "tier", "depth", "occlusion", "occluder"):
                np.testing.assert_array_equal(
                    getattr(read.detections, name), getattr(traced.detections, name)
                )
            assert read.detections.tier.dtype == traced.detections.tier.dtype
            assert [t.track_id for t in read.tracks] == [t.track_id for t in traced.tracks]
            for read_stage, stage in zip(read.stages, traced.stages, strict=True):
                assert_stages_equal(read_stage, stage)
            assert read.events == traced.events
            np.testing.assert_array_equal(read.outputs, traced.outputs)
            np.testing.assert_array_equal(decisions(read).track_ids, decisions(traced).track_ids)
            assert decisions(read).decided_by == decisions(traced).decided_by
    assert full.trace(999) is None


def test_track_states_equal_the_trace(run: TracedRun, full: Recording) -> None:
    for frame in run.frames:
        for track in frame.result.trace.tracks:
            state = full.track(frame.index, track.track_id)
            np.testing.assert_array_equal(state.state, track.state)
            np.testing.assert_array_equal(state.covariance, track.covariance)
            np.testing.assert_array_equal(state.predicted_box, track.predicted_box)
            np.testing.assert_array_equal(state.last_observation, track.last_observation)
            assert state.noise_scale == track.noise_scale and state.occlusion == track.occlusion
            assert (state.age, state.hit_streak, state.time_since_update) == (
                track.age,
                track.hit_streak,
                track.time_since_update,
            )
            if track.posterior_state is None:
                assert state.posterior_state is None
            else:
                np.testing.assert_array_equal(state.posterior_state, track.posterior_state)
                np.testing.assert_array_equal(state.posterior_covariance, track.posterior_covariance)
    series = full.track_series(1)
    assert full.track_series(999) is None and full.track(5, 999) is None
    assert series.frames.tolist() == list(range(2, 31))
    assert series.state.shape == (29, 9) and series.covariance.shape == (29, 9, 9)


def test_clouds_and_voxels_equal_the_trace(run: TracedRun, full: Recording) -> None:
    for frame in run.frames:
        for track in frame.result.trace.tracks:
            points = full.points(frame.index, track.track_id)
            assert points.dtype == np.float32
            np.testing.assert_array_equal(points, track.cloud)
            shown = full.voxels(frame.index, track.track_id)
            np.testing.assert_array_equal(shown, voxel_indices(track.cloud, frame.result.trace.voxel_size))


def test_covariance_ellipsoid_is_the_kf_uncertainty_in_camera_space(run: TracedRun, full: Recording) -> None:
    camera = run.camera
    for frame in run.frames[1:]:
        for track in frame.result.trace.tracks:
            x, y, d = track.state[[0, 1, 4]]
            ellipsoid = full.covariance(frame.index, track.track_id)
            expected_centre = [(x - camera.cx) * d / camera.fx, (y - camera.cy) * d / camera.fy, d]
            np.testing.assert_allclose(ellipsoid.centre, expected_centre, rtol=1e-6)
            # Rebuild the camera-space covariance from the stored ellipsoid and compare with J P J^T.
            rotation = Rotation.from_quat(ellipsoid.rotation_xyzw).as_matrix()
            stored = rotation @ np.diag((ellipsoid.half_sizes / COVARIANCE_SIGMAS) ** 2) @ rotation.T
            jacobian = np.array(
                [
                    [d / camera.fx, 0, (x - camera.cx) / camera.fx],
                    [0, d / camera.fy, (y - camera.cy) / camera.fy],
                    [0, 0, 1],
                ]
            )
            picked = track.covariance[np.ix_([0, 1, 4], [0, 1, 4])]
            np.testing.assert_allclose(stored, jacobian @ picked @ jacobian.T, rtol=1e-4, atol=1e-9)


def test_depth_masks_and_image_round_trip(run: TracedRun, full: Recording) -> None:
    for frame in run.frames[::7]:
        depth = full.depth(frame.index)
        np.testing.assert_allclose(depth, frame.inputs.depth, atol=0.0005 + 1e-6)  # stored in mm
        assert np.abs(full.rgb(frame.index).astype(int) - frame.image).mean() < 8  # JPEG
        # Every visible mask pixel carries the id of the track its detection went to; nearer wins.
        trace = frame.result.trace
        shape = (run.sequence.height, run.sequence.width)
        stack = np.array([m.to_full(shape) for m in frame.inputs.masks])
        nearest = np.argmin(np.where(stack, trace.detections.depth[:, None, None], np.inf), axis=0)
        ids = decisions(trace).track_ids
        expected = np.where(stack.any(axis=0), np.where(ids >= 0, ids, UNMATCHED_DETECTION_ID)[nearest], 0)
        np.testing.assert_array_equal(full.masks(frame.index), expected)


def test_results_equal_the_tracker_outputs(run: TracedRun, full: Recording, light: Recording) -> None:
    expected = [(f.index, int(row[4]), row[:4]) for f in run.frames for row in f.result.tracks]
    for recording in (full, light):
        rows = recording.results()
        assert format_results(row[:3] for row in rows) == format_results(expected)
        assert [(r.frame, r.track_id) for r in rows] == [(f, i) for f, i, _ in expected]
        assert all(np.array_equal(r.box, box) for r, (_, _, box) in zip(rows, expected, strict=True))


def test_events_equal_the_trace_plus_id_switches(run: TracedRun, full: Recording, light: Recording) -> None:
    expected = [
        (f.index, e.kind, e.track_id, e.det_index, e.detail)
        for f in run.frames
        for e in f.result.trace.events
    ]
    tracker_events = [
        (e.frame, e.kind, e.track_id, e.det_index, e.detail) for e in full.events() if e.gt_id < 0
    ]
    assert tracker_events == expected
    assert {e[1] for e in expected} == {"birth", "lost", "death", "recovered", "reupdated"}
    [switch] = full.events(kinds={"id_switch"})
    assert (switch.frame, switch.gt_id, switch.prev_track_id, switch.track_id) == (12, 3, 2, 5)
    assert switch.prev_match_frame == 11 and switch.detail == "last matched to 2 at frame 11"
    assert full.id_switches() == [SWITCH]
    unevaluated = open_recording(
        write(run, light.path.with_name("unevaluated.rrd"), "light", evaluated=False)
    )
    assert unevaluated.id_switches() is None


def test_tracks_and_detections(run: TracedRun, full: Recording) -> None:
    spans = {s.track_id: (s.first_frame, s.last_frame) for s in full.tracks}
    assert spans[4] == (2, 15)  # the walker that left the image dies at frame 15 (max_age 8)
    for frame in run.frames:
        dets = frame.result.trace.detections
        record = full.detections(frame.index)
        np.testing.assert_array_equal(record.boxes, dets.boxes)
        np.testing.assert_array_equal(record.tier, dets.tier)
        np.testing.assert_array_equal(record.depth, dets.depth)
        np.testing.assert_array_equal(record.occlusion, dets.occlusion)
        assert record.clouds == []


def test_a_dead_track_is_cleared_in_the_3d_view(full: Recording) -> None:
    # The viewer's latest-at would keep a dead track's cloud forever; this reads the layout directly.
    # Flat clears of each of its entities (Rerun 0.47 deprecates recursive ones).
    stream = rr.chunk.RrdReader(full.path).store().stream()
    clears = {
        chunk.entity_path: chunk.to_record_batch().column("frame").to_pylist()
        for chunk in stream.filter(content="/world/camera/tracks/4/**", components="Clear:is_recursive")
    }
    assert clears == {f"/world/camera/tracks/4/{part}": [16] for part in ("points", "voxels", "covariance")}
    assert full.points(16, 4) is None and full.covariance(16, 4) is None


def test_light_mode_has_no_images_or_clouds_but_everything_else(run: TracedRun, light: Recording) -> None:
    assert light.properties.mode == "light"
    for frame in run.frames:
        assert light.rgb(frame.index) is None and light.depth(frame.index) is None
        assert light.masks(frame.index) is None
        for track in frame.result.trace.tracks:
            assert light.points(frame.index, track.track_id) is None
            assert light.voxels(frame.index, track.track_id) is None
            assert light.covariance(frame.index, track.track_id) is not None
            np.testing.assert_array_equal(light.track(frame.index, track.track_id).state, track.state)
        for stage in frame.result.trace.stages:
            assert_stages_equal(light.stage(frame.index, stage.name), stage)
    assert len(light.events()) == sum(len(f.result.trace.events) for f in run.frames) + 1


def test_light_mode_is_much_smaller(full: Recording, light: Recording) -> None:
    assert light.path.stat().st_size < full.path.stat().st_size / 2


def test_strided_raw_depth_round_trips(run: TracedRun, tmp_path: Path) -> None:
    path = write(run, tmp_path / "strided.rrd", depth_storage=DepthStorage(encoding="raw", max_width=160))
    recording = open_recording(path)
    depth = recording.depth(5)
    truth = run.frames[4].inputs.depth
    assert depth.shape == truth.shape
    np.testing.assert_allclose(depth[::2, ::2], truth[::2, ::2], atol=0.0005 + 1e-6)
    np.testing.assert_allclose(depth[1::2, 1::2], truth[::2, ::2], atol=0.0005 + 1e-6)


def test_strided_camera_maps_stored_pixels_to_their_full_resolution_rays(run: TracedRun) -> None:
    camera, stride = run.camera, 3
    small = strided_camera(camera, stride)
    stored = np.array([0.5, 4.5])  # centres of stored pixels 0 and 4 = full-res pixels 0 and 12
    np.testing.assert_allclose(
        (stored - small.cx) / small.fx, (stride * (stored - 0.5) + 0.5 - camera.cx) / camera.fx
    )


def test_batched_tensor_column_is_what_rr_tensor_builds() -> None:
    # The writer builds cue-matrix columns in Arrow itself; they must be byte-for-byte rr.Tensor's.
    matrices = [np.arange(6.0).reshape(2, 3), np.empty((0, 4)), np.eye(3)]
    column = tensor_column(matrices)
    ours = column.as_arrow_array().values  # one struct per row
    for i, matrix in enumerate(matrices):
        reference = rr.Tensor(matrix, dim_names=("detection", "track")).as_component_batches()[0]
        assert column.component_descriptor() == reference.component_descriptor()
        assert ours.slice(i, 1).equals(reference.as_arrow_array())


def test_big_data_reads_the_same_in_any_order(run: TracedRun, full: Recording) -> None:
    """The reader's chunk cursor goes forward and keeps a few chunks: frames in order, backwards, jumping
    about and missing must read exactly as each frame read on its own from a freshly opened file."""
    frames = [f.index for f in run.frames]
    alone = {f: open_recording(full.path).masks(f) for f in frames}
    again = open_recording(full.path)
    for order in (frames, frames[::-1], [frames[3], frames[1], frames[-1], frames[0], frames[2]]):
        for frame in order:
            np.testing.assert_array_equal(again.masks(frame), alone[frame])
    assert again.masks(max(frames) + 5) is None and again.depth(frames[0]) is not None


class Clock:
    """A stand-in for the recording module's `time`: it moves only when the test moves it."""

    def __init__(self) -> None:
        self.now = 0.0

    def monotonic(self) -> float:
        return self.now


@pytest.mark.parametrize(("send_seconds", "flushed"), [(0.0, [4] * 7), (0.5, [4, 20])])
def test_a_slow_send_spaces_the_flushes_out(
    run: TracedRun,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    send_seconds: float,
    flushed: list[int],
) -> None:
    """Frames of 0.25 s: FLUSH_SECONDS (1 s) flushes every 4th of the 30 frames, unless a send takes
    0.5 s: then the next waits 0.5 / SEND_SHARE = 5 s (20 frames). The close sends the rest."""
    clock = Clock()
    monkeypatch.setattr(recording_module, "time", clock)
    monkeypatch.setattr(columns_module, "time", clock)
    sent: list[int] = []
    buffer_send = columns_module.ColumnBuffer.send

    def timed_send(buffer: columns_module.ColumnBuffer, rec: rr.RecordingStream) -> None:
        sent.append(buffer.frames)
        clock.now += send_seconds
        buffer_send(buffer, rec)

    monkeypatch.setattr(columns_module.ColumnBuffer, "send", timed_send)
    path = tmp_path / "slow.rrd"
    with RecordingWriter(path, sequence=run.sequence, config=run.config.to_dict(), mode="light") as writer:
        for frame in run.frames:
            clock.now += 0.25
            writer.log_frame(frame.index, frame.result.trace)
        assert sent == flushed  # frames per flush before the close
    assert sum(sent) == len(run.frames)
    assert open_recording(path).frames.tolist() == [f.index for f in run.frames]


def test_frames_waiting_to_be_sent_do_not_keep_the_clouds(run: TracedRun, tmp_path: Path) -> None:
    """A slow send leaves many frames buffered: what waits must not hold each track's cloud (at 150
    people 1080p, ~10 MB a frame)."""
    path = tmp_path / "buffered.rrd"
    with RecordingWriter(path, sequence=run.sequence, config=run.config.to_dict(), mode="full") as writer:
        for frame in run.frames[:6]:
            writer.log_frame(frame.index, frame.result.trace)
        waiting = [row.track for rows in writer._track_rows.values() for row in rows]
        assert waiting and all(track.cloud.size == 0 for track in waiting)
    assert any(track.cloud.size for frame in run.frames[:6] for track in frame.result.trace.tracks)


def test_a_flush_is_due_once_the_buffered_rows_hold_flush_bytes(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = Clock()
    monkeypatch.setattr(columns_module, "time", clock)
    buffer = columns_module.ColumnBuffer()
    buffer.last_send_seconds = 100.0  # a slow send: only the bytes can make the flush due
    monkeypatch.setattr(columns_module, "FLUSH_BYTES", 2 * 1000 * 3 * 8)  # two clouds of 1000 points
    cloud = np.zeros((1000, 3), np.float64)
    buffer.add("/a", 1, {(rr.Points3D, "positions"): cloud})
    buffer.add("/a", 2, {(rr.Points3D, "positions"): cloud[:999]})
    assert not buffer.due()
    buffer.add("/a", 3, {(rr.Points3D, "positions"): cloud[:1]})
    assert buffer.due()
