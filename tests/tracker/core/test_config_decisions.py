"""The choices the paper leaves open: each a named config field whose effect is what it says."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import CAMERA, HEIGHT, WIDTH, Walker, frame_inputs
from tests.helpers.walkers import SCENE_CONFIG, traced_run
from tracker.clouds import measure_objects
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.masks import InstanceMask

WALKERS = [Walker(10, 60, 40, 100, 4.0, 3.0), Walker(260, 70, 38, 95, 9.0, -3.0)]


def track(config, frames: int = 40, segmenter: bool = True):
    tracker = GraspTracker(config, trace=True)
    out = []
    for frame in range(frames):
        inputs = frame_inputs(WALKERS, frame)
        if not segmenter:
            inputs = FrameInputs(
                inputs.detections, inputs.depth, "m", inputs.masks, inputs.embeddings, CAMERA
            )
        out.append(tracker.update(inputs))
    return out


def test_principal_point_box_centre_moves_the_cloud_by_the_offset() -> None:
    depth = np.full((HEIGHT, WIDTH), 5.0, np.float32)
    box = np.array([[40.0, 20.0, 80.0, 100.0]])
    masks = [InstanceMask.from_box(box[0], (HEIGHT, WIDTH))]
    _, camera_pp, _ = measure_objects(depth, "m", CAMERA, box, masks, build_clouds=True)
    _, box_pp, _ = measure_objects(
        depth, "m", CAMERA, box, masks, build_clouds=True, box_centre_principal_point=True
    )
    shift_x = (60.0 - CAMERA.cx) * 5.0 / CAMERA.fx
    shift_y = (60.0 - CAMERA.cy) * 5.0 / CAMERA.fy
    np.testing.assert_allclose(camera_pp.points[:, 0] - box_pp.points[:, 0], shift_x, atol=1e-5)
    np.testing.assert_allclose(camera_pp.points[:, 1] - box_pp.points[:, 1], shift_y, atol=1e-5)
    # Under the box-centre convention every object is centred on the optical axis.
    assert abs(float(box_pp.points[:, 0].mean())) < 0.01


def test_global_voxel_grid_agrees_with_the_pair_grid_on_a_clean_scene() -> None:
    pair = track(GRASPTRACK)
    global_ = track(GRASPTRACK.replace(voxel_grid="global"))
    assert [r.tracks[:, 4].tolist() for r in pair] == [r.tracks[:, 4].tolist() for r in global_]
    a, b = pair[20].trace.stage("high").cues["voxel_iou"], global_[20].trace.stage("high").cues["voxel_iou"]
    assert np.abs(a - b).max() < 0.35 and ((a > 0.3) == (b > 0.3)).all()


def test_track_cloud_sources() -> None:
    with pytest.raises(ValueError, match="box-prompted segmenter"):
        track(GRASPTRACK, frames=3, segmenter=False)
    last = track(GRASPTRACK.replace(track_cloud="last_observed"), segmenter=False)
    trace = last[10].trace
    # The stage-1 cloud of a track is the cloud of the detection it matched last frame.
    previous = last[9].trace
    matched = {int(t): int(d) for d, t in previous.stage("high").matches}
    for track_trace in trace.tracks:
        det = matched[track_trace.track_id]
        np.testing.assert_array_equal(track_trace.cloud, previous.detections.clouds[det])


def prompts_at_recovery(config: TrackerConfig) -> tuple[np.ndarray, np.ndarray]:
    """One walker seen at frames 0-14, hidden at 15-20, seen again where it stopped: its prediction has
    run on, so OCR (last observation vs detection) recovers it. Returns the boxes the segmenter was
    prompted with at the recovery frame, and the track's last observed box there."""
    walkers = [Walker(20, 60, 40, 100, 5.0, 8.0)]
    tracker = GraspTracker(config, trace=True)
    for frame in range(30):
        visible = not (15 <= frame < 21)
        inputs = frame_inputs(walkers, min(frame, 14))
        prompted: list[np.ndarray] = []

        def segment(boxes: np.ndarray, answer=inputs.segment_boxes, prompted=prompted) -> list[InstanceMask]:
            prompted.append(np.array(boxes, dtype=np.float64).reshape(-1, 4))
            return answer(boxes)

        dets = inputs.detections if visible else np.empty((0, 5))
        masks = inputs.masks if visible else []
        emb = inputs.embeddings if visible else np.empty((0, 16))
        trace = tracker.update(FrameInputs(dets, inputs.depth, "m", masks, emb, CAMERA, segment)).trace
        recovered = [e for e in trace.events if e.kind == "recovered"]
        if recovered:
            track = trace.track(recovered[0].track_id)
            return np.concatenate([np.empty((0, 4)), *prompted]), track.last_observation[:4]
    raise AssertionError("OCR never recovered the track")


def test_ocr_can_prompt_the_last_observed_box() -> None:
    # The default prompts the segmenter with the track's last observed box on the recovering frame.
    prompts, last_box = prompts_at_recovery(GRASPTRACK)
    assert (prompts == last_box).all(axis=1).any()
    # last_observed takes the last observed cloud as it is: the segmenter only sees predicted boxes.
    prompts, last_box = prompts_at_recovery(GRASPTRACK.replace(ocr_track_cloud="last_observed"))
    assert prompts.size and not (prompts == last_box).all(axis=1).any()


@pytest.mark.parametrize("association", ["voxel", "mask_iou"])
def test_ocr_prompt_leaves_out_the_detections_already_matched(association: str) -> None:
    """The walkers scene: walkers 2 and 3 come back from behind nearer walkers who stand in their last
    observed boxes, and whom stage 1 has matched. The prompt on a last box returns the occluder's mask,
    which is that matched detection's: the track has no shape of its own, the pair takes its box IoU
    (empty_cloud) and OCR recovers the walker. Without the rule the occluder's mask meets the detection
    nowhere: no recovery. Both shape cues share the rule."""
    config = SCENE_CONFIG.replace(association=association)
    ruled = traced_run(frames=30, config=config)
    unruled = traced_run(frames=30, config=config.replace(ocr_prompt_excludes_matched=False))

    def recoveries(run) -> list[tuple[int, int]]:
        events = [(f.index, e) for f in run.frames for e in f.result.trace.events]
        return [(index, e.track_id) for index, e in events if e.kind == "recovered"]

    assert {track for _, track in recoveries(ruled)} == {2, 3}
    assert recoveries(unruled) == []
    frame = ruled.frames[recoveries(ruled)[0][0] - 1].result.trace
    ocr = frame.stage("ocr")
    for row, track in ocr.matches:
        i, j = list(ocr.det_rows).index(row), list(ocr.track_ids).index(track)
        # The empty shape's fallback: both shape cues are the pair's box IoU.
        assert ocr.cues["voxel_iou"][i, j] == ocr.cues["mask_iou"][i, j] == ocr.cues["iou2d"][i, j] > 0.3


def test_occlusion_test_by_voxels_ignores_overlaps_separated_in_depth() -> None:
    """Two boxes overlapping 0.8 in 2D, 5 m apart in depth, each mask on its own surface: the 2D test
    (paper) calls the far one occluded, the voxel test does not (their clouds share no voxel)."""
    walkers = [Walker(100, 60, 40, 100, 4.0, 0.0), Walker(104, 60, 40, 100, 9.0, 0.0)]
    inputs = frame_inputs(walkers, 0)
    depth = inputs.depth.copy()
    depth[:, 124:144] = 9.0  # the far person shows on the right, beside the near one
    near, far = np.zeros((HEIGHT, WIDTH), bool), np.zeros((HEIGHT, WIDTH), bool)
    near[60:160, 100:124] = True
    far[60:160, 124:144] = True
    masks = [InstanceMask.from_full(near), InstanceMask.from_full(far)]
    framed = FrameInputs(
        inputs.detections, depth, "m", masks, inputs.embeddings, CAMERA, inputs.segment_boxes
    )
    planar = GraspTracker(GRASPTRACK, trace=True).update(framed).trace.detections
    voxel = (
        GraspTracker(GRASPTRACK.replace(occlusion_test="voxel"), trace=True).update(framed).trace.detections
    )
    assert planar.occlusion[1] > 0.6 and planar.occluder[1] == 0
    assert voxel.occlusion.tolist() == [0.0, 0.0]


def test_docm_depth_scale_zero_is_planar_ocm() -> None:
    flat = track(GRASPTRACK.replace(docm_depth_scale=0.0))
    planar = track(GRASPTRACK.replace(docm=False))
    for a, b in zip(flat, planar, strict=True):
        stage_a, stage_b = a.trace.stage("high"), b.trace.stage("high")
        if stage_a is not None and stage_b is not None and stage_a.cues["direction"].size:
            np.testing.assert_allclose(stage_a.cues["direction"], stage_b.cues["direction"], atol=1e-12)


def test_appearance_needs_geometric_overlap() -> None:
    # Off by default, as in Deep OC-SORT and DiffMOT; the switch zeroes appearance without overlap.
    assert GRASPTRACK.appearance_needs_overlap is False
    strict = track(GRASPTRACK.replace(appearance_needs_overlap=True))[20].trace.stage("high")
    loose = track(GRASPTRACK)[20].trace.stage("high")
    no_overlap = strict.cues["voxel_iou"] <= 0
    assert no_overlap.any()
    assert (strict.cues["appearance"][no_overlap] == 0).all()
    assert (loose.cues["appearance"][no_overlap] != 0).any()
