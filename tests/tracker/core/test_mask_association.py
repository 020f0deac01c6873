"""Mask IoU as the tracker's geometric cue (`association mask_iou`): it gates and assigns every stage from
the same masks the clouds are built from (the detections' masks, the tracks' prompted masks), with the
empty-shape rule and OCR's last-observation rule of voxel IoU, and needs no depth."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import HEIGHT, WIDTH, Walker, frame_inputs
from tracker.config import GRASPTRACK, OCSORT
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.mask_iou import PixelSets, mask_iou_matrix
from tracker.masks import InstanceMask

WALKERS = [Walker(60, 40, 40, 100, 5.0, 2.0), Walker(200, 50, 40, 90, 8.0, -2.0)]
EMPTY = InstanceMask(0, 0, np.zeros((0, 0), bool))
MASK_RUN = GRASPTRACK.replace(association="mask_iou", appearance=False)


def replaced(inputs: FrameInputs, **changes: object) -> FrameInputs:
    fields = {
        "detections": inputs.detections,
        "depth": inputs.depth,
        "depth_unit": inputs.depth_unit,
        "masks": inputs.masks,
        "embeddings": inputs.embeddings,
        "camera": inputs.camera,
        "segment_boxes": inputs.segment_boxes,
        "image_size": inputs.image_size,
    }
    return FrameInputs(**{**fields, **changes})  # type: ignore[arg-type]


def test_mask_iou_decides_every_stage_from_the_detections_and_the_prompted_masks() -> None:
    tracker = GraspTracker(MASK_RUN, trace=True)
    tracker.update(frame_inputs(WALKERS, 0))
    inputs = frame_inputs(WALKERS, 1)
    predicted = np.array([t.kf.x for t in tracker.tracks])  # before the update's prediction
    result = tracker.update(inputs)
    stage = result.trace.stage("high")
    assert stage.geometric_cue == "mask_iou"
    prompted = inputs.segment_boxes(np.array([t.predicted_box for t in result.trace.tracks]))
    expected = mask_iou_matrix(
        PixelSets.of(inputs.detections[:, :4], inputs.masks, (HEIGHT, WIDTH)),
        PixelSets.of(np.array([t.predicted_box for t in result.trace.tracks]), prompted, (HEIGHT, WIDTH)),
    )
    np.testing.assert_array_equal(stage.cues["mask_iou"], expected)
    np.testing.assert_array_equal(stage.gate, expected >= MASK_RUN.iou_threshold)
    assert predicted.shape[0] == 2 and sorted(stage.matches[:, 1].tolist()) == [1, 2]
    # The other shape cue is traced beside it, and never decides.
    assert "voxel_iou" in stage.cues and "iou2d" in stage.cues


def test_mask_iou_needs_no_depth_map() -> None:
    """OC-SORT with mask IoU: masks and the frame's size, no depth; the same matches as with the depth."""
    config = OCSORT.replace(association="mask_iou")
    with_depth, without = GraspTracker(config), GraspTracker(config)
    for frame in range(6):
        inputs = frame_inputs(WALKERS, frame, embeddings=False)
        a = with_depth.update(inputs)
        b = without.update(replaced(inputs, depth=None, image_size=(HEIGHT, WIDTH)))
        np.testing.assert_array_equal(a.tracks, b.tracks)
    assert len(b.tracks) == 2


def test_mask_iou_without_masks_is_refused_in_one_line() -> None:
    tracker = GraspTracker(OCSORT.replace(association="mask_iou"))
    inputs = replaced(frame_inputs(WALKERS, 0), masks=None)
    with pytest.raises(ValueError, match="projection 'mask' needs one mask per detection"):
        tracker.update(inputs)


@pytest.mark.parametrize(
    ("policy", "matched", "tracks_after"),
    [("iou2d", True, 1), ("zero", False, 2), ("skip", False, 1)],
)
def test_a_detection_with_an_empty_mask(policy: str, matched: bool, tracks_after: int) -> None:
    """The empty-shape rule of voxel IoU: iou2d falls back to the box IoU, zero keeps mask IoU 0 (a new
    track), skip leaves the detection out of the frame."""
    walker = WALKERS[:1]
    tracker = GraspTracker(MASK_RUN.replace(empty_cloud=policy), trace=True)
    tracker.update(frame_inputs(walker, 0))
    result = tracker.update(replaced(frame_inputs(walker, 1), masks=[EMPTY]))
    assert (tracker.tracks[0].time_since_update == 0) is matched
    assert len(tracker.tracks) == tracks_after
    stage = result.trace.stage("high")
    if policy == "skip":
        assert stage.det_rows.size == 0
    else:
        expected = stage.cues["iou2d"][0, 0] if policy == "iou2d" else 0.0
        assert stage.cues["mask_iou"][0, 0] == expected


def test_ocr_compares_with_the_last_observed_mask_and_not_a_birth_mask() -> None:
    """With ocr_track_cloud=last_observed, a track lost for a frame is recovered in OCR on the mask of its
    last match; a track never matched has no last observation, so its birth mask does not stand in for
    one. (The default, last_box_mask, prompts this frame's masks at the last boxes: test_config_decisions.)"""
    walker = WALKERS[:1]

    def empty_prompts(boxes: np.ndarray) -> list[InstanceMask]:
        return [EMPTY] * len(boxes)

    config = MASK_RUN.replace(empty_cloud="zero", ocr_track_cloud="last_observed")
    tracker = GraspTracker(config, trace=True)
    tracker.update(frame_inputs(walker, 0))
    tracker.update(frame_inputs(walker, 1))  # matched: the mask of frame 1 is its last
    result = tracker.update(replaced(frame_inputs(walker, 1), segment_boxes=empty_prompts))
    ocr = result.trace.stage("ocr")
    assert ocr is not None and ocr.cues["mask_iou"][0, 0] == 1.0  # the same mask as its last match
    assert ("recovered", 1) in [(e.kind, e.track_id) for e in result.trace.events]

    newborn = GraspTracker(config, trace=True)
    newborn.update(frame_inputs(walker, 0))
    result = newborn.update(replaced(frame_inputs(walker, 0), segment_boxes=empty_prompts))
    assert result.trace.stage("ocr").cues["mask_iou"].tolist() == [[0.0]]
    assert ("birth", 2) in [(e.kind, e.track_id) for e in result.trace.events]
