"""Empty clouds (an empty mask, or no valid depth under it) never degrade voxel association silently:
they are counted in every FrameResult, and `empty_cloud` says what a pair with one does."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import HEIGHT, WIDTH, Walker, frame_inputs
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.masks import InstanceMask

WALKER = [Walker(60, 40, 40, 100, 5.0, 1.0)]
EMPTY = InstanceMask(0, 0, np.zeros((0, 0), bool))
CONFIG = GRASPTRACK.replace(appearance=False)


def with_masks(
    inputs: FrameInputs, masks: list[InstanceMask] | None = None, segmenter: bool = True
) -> FrameInputs:
    def empty_prompts(boxes: np.ndarray) -> list[InstanceMask]:
        return [EMPTY] * len(boxes)

    return FrameInputs(
        inputs.detections,
        inputs.depth,
        "m",
        inputs.masks if masks is None else masks,
        inputs.embeddings,
        inputs.camera,
        inputs.segment_boxes if segmenter else empty_prompts,
    )


def run(config: TrackerConfig, second: FrameInputs) -> tuple[GraspTracker, list]:
    tracker = GraspTracker(config, trace=True)
    results = [tracker.update(frame_inputs(WALKER, 0)), tracker.update(second)]
    return tracker, results


def test_empty_clouds_are_counted_whether_traced_or_not() -> None:
    second = with_masks(frame_inputs(WALKER, 1), masks=[EMPTY])
    for trace in (False, True):
        tracker = GraspTracker(CONFIG, trace=trace)
        first = tracker.update(frame_inputs(WALKER, 0))
        result = tracker.update(second)
        assert first.clouds is not None and first.clouds.empty_detections == 0
        assert (result.clouds.detections, result.clouds.empty_detections) == (1, 1)
        assert (result.clouds.tracks, result.clouds.empty_tracks) == (1, 0)
    # 2D association builds no clouds, so there is nothing to count.
    assert GraspTracker(CONFIG.replace(association="iou2d")).update(second).clouds is None


@pytest.mark.parametrize(
    ("policy", "matched", "tracks_after"),
    [("iou2d", True, 1), ("zero", False, 2), ("skip", False, 1)],
)
def test_a_detection_with_an_empty_cloud(policy: str, matched: bool, tracks_after: int) -> None:
    """iou2d: the pair falls back to its box IoU and the track keeps its detection; zero: voxel IoU 0, the
    detection starts a second track; skip: it takes no part, the track misses a frame and nobody is born."""
    tracker, results = run(
        CONFIG.replace(empty_cloud=policy), with_masks(frame_inputs(WALKER, 1), masks=[EMPTY])
    )
    assert (tracker.tracks[0].time_since_update == 0) is matched
    assert len(tracker.tracks) == tracks_after
    stage = results[1].trace.stage("high")
    if policy == "skip":
        assert stage.det_rows.size == 0
    else:
        expected = stage.cues["iou2d"][0, 0] if policy == "iou2d" else 0.0
        assert stage.cues["voxel_iou"][0, 0] == expected and bool(expected > 0.9) is matched


@pytest.mark.parametrize(("policy", "matched"), [("iou2d", True), ("zero", False)])
def test_a_track_with_an_empty_cloud(policy: str, matched: bool) -> None:
    """The track's predicted box prompts an empty mask: the same rule applies to the pair."""
    tracker, _ = run(CONFIG.replace(empty_cloud=policy), with_masks(frame_inputs(WALKER, 1), segmenter=False))
    assert (tracker.tracks[0].time_since_update == 0) is matched


def test_a_never_matched_track_is_not_recovered_through_its_birth_cloud() -> None:
    """OC-SORT's placeholder rule in OCR: a track that was born and never matched has no last observation,
    so its birth cloud does not stand in for one. Here its predicted-box prompt comes back empty (voxel
    IoU 0 under `zero`), stage 1 cannot match it, and OCR must not either: the detection starts a new
    track, as OC-SORT's placeholder box (IoU 0) would make it."""
    tracker = GraspTracker(CONFIG.replace(empty_cloud="zero"), trace=True)
    tracker.update(frame_inputs(WALKER, 0))
    result = tracker.update(with_masks(frame_inputs(WALKER, 0), segmenter=False))
    kinds = [(e.kind, e.track_id) for e in result.trace.events]
    assert ("recovered", 1) not in kinds and ("birth", 2) in kinds
    ocr = result.trace.stage("ocr")
    assert ocr is not None and ocr.cues["voxel_iou"].tolist() == [[0.0]]


def test_unknown_policy_is_refused() -> None:
    with pytest.raises(ValueError, match="empty_cloud must be one of"):
        GRASPTRACK.replace(empty_cloud="guess")


def test_masks_outside_the_image_give_empty_clouds_not_errors() -> None:
    inputs = frame_inputs(WALKER, 1)
    outside = InstanceMask(WIDTH + 5, HEIGHT + 5, np.ones((4, 4), bool))
    tracker, results = run(CONFIG, with_masks(inputs, masks=[outside]))
    assert results[1].clouds.empty_detections == 1 and tracker.tracks[0].time_since_update == 0
