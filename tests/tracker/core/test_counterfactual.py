"""Counterfactuals (tracker.counterfactual): a stage re-solved with its own cue gives its own matches on
every stage of whole scenarios; with another cue, hand-built switches where only the mask separates the
pair, where only depth does, and where nothing does."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import CAMERA, HEIGHT, WIDTH
from tracker.clouds import CloudSet, measure_objects
from tracker.config import GRASPTRACK, OCSORT
from tracker.counterfactual import resolve, stage_total, verdict
from tracker.cues import iou2d
from tracker.grasptrack import GraspTracker
from tracker.io.synthetic import load_scenario
from tracker.mask_iou import PixelSets, mask_iou_matrix
from tracker.masks import InstanceMask
from tracker.perception.pipeline import Perception
from tracker.perception.synthetic import SyntheticPerception
from tracker.trace import StageTrace
from tracker.voxels import voxel_iou_matrix

CONFIGS = {
    "grasptrack": GRASPTRACK,
    "iou2d": GRASPTRACK.replace(association="iou2d"),
    "mask": GRASPTRACK.replace(association="mask_iou"),
    "ocsort byte": OCSORT.replace(use_byte=True),
    "overlap": GRASPTRACK.replace(appearance_needs_overlap=True),
}


@pytest.mark.parametrize("scene", ["crossing", "dance"])
@pytest.mark.parametrize("name", CONFIGS)
def test_the_own_cue_gives_every_stages_own_matches(scene: str, name: str) -> None:
    config = CONFIGS[name]
    sequence = load_scenario(scene, frames=60)
    providers = SyntheticPerception.for_sequence(sequence)
    perception = Perception(
        providers.detector, providers.depth, providers.segmenter, providers.embedder, providers.camera
    )
    tracker = GraspTracker(config, trace=True)
    stages = 0
    for frame in perception.frames(sequence):
        trace = tracker.update(frame.inputs()).trace
        for stage in trace.stages:
            np.testing.assert_array_equal(resolve(stage, stage.geometric_cue, config), stage.matches)
            if stage.name == "high":
                np.testing.assert_array_equal(
                    stage_total(stage, stage.geometric_cue, config), stage.cues["total"]
                )
            stages += 1
    assert stages > 60


def band(left: int, right: int, top: int = 40, bottom: int = 140) -> InstanceMask:
    """A person-like mask: columns left..right-1 of rows top..bottom-1."""
    full = np.zeros((HEIGHT, WIDTH), bool)
    full[top:bottom, left:right] = True
    return InstanceMask.from_full(full)


Shape = tuple[tuple[float, float], InstanceMask, float]
"""An object as the stage sees it: its box's columns (rows 40-140), its mask, its depth in metres."""


def cloud(mask: InstanceMask, depth_m: float) -> CloudSet:
    depth = np.full((HEIGHT, WIDTH), depth_m, np.float32)
    measured = measure_objects(depth, "m", CAMERA, np.zeros((1, 4)), [mask], build_clouds=True)
    assert measured.clouds is not None
    return measured.clouds


def high_stage(detection: Shape, tracks: list[Shape]) -> StageTrace:
    """Stage 1 of one detection (row 0) against tracks 1 and 2, every geometric cue computed as the
    tracker computes it; no direction or appearance, so each cue alone decides."""
    (left, right), det_mask, det_depth = detection
    boxes = np.array([[a, 40.0, b, 140.0] for (a, b), _, _ in tracks])
    iou = iou2d(np.array([[left, 40.0, right, 140.0]]), boxes)
    det_pixels = PixelSets.of(np.zeros((1, 4)), [det_mask], (HEIGHT, WIDTH))
    mask = mask_iou_matrix(det_pixels, PixelSets.of(boxes, [m for _, m, _ in tracks], (HEIGHT, WIDTH)))
    track_clouds = CloudSet.from_list([cloud(m, d).cloud(0) for _, m, d in tracks])
    voxel = voxel_iou_matrix(cloud(det_mask, det_depth), track_clouds, 0.05)
    cues = {"iou2d": iou, "mask_iou": mask, "voxel_iou": voxel, "direction": np.zeros_like(iou)}
    cues["total"] = cues["iou2d"] + cues["direction"]
    empty = np.empty((0, 2), np.int64)
    return StageTrace("high", np.array([0]), np.array([1, 2]), cues, "iou2d", iou >= 0.3, False, empty, empty)


SWITCH = {"decided_by": "high", "det_row": 0, "prev_track": 1, "new_track": 2}
"""The object of row 0 was on track 1 and went to track 2 in stage 1."""
NO_APPEARANCE = GRASPTRACK.replace(appearance=False)


def verdicts(stage: StageTrace) -> dict[str, str]:
    cues = ("iou2d", "mask_iou", "voxel_iou")
    return {cue: verdict([stage], cue=cue, config=NO_APPEARANCE, **SWITCH) for cue in cues}


def test_a_pair_only_the_mask_separates() -> None:
    """The detection's box overlaps the other track's box more than its own track's, but its mask (a body
    at the left of its box) lies on its own track's mask and not on the other's: box IoU gives the object
    away; mask IoU keeps it, and voxel IoU, on the same flat depth, keeps it too."""
    detection = ((50.0, 115.0), band(50, 75), 6.0)
    own = ((40.0, 100.0), band(45, 75), 6.0)
    other = ((55.0, 120.0), band(90, 120), 6.0)
    stage = high_stage(detection, [own, other])
    assert stage.cues["iou2d"][0, 1] > stage.cues["iou2d"][0, 0] > 0.3  # the boxes favour the other track
    assert stage.cues["mask_iou"][0, 1] == 0.0
    assert verdicts(stage) == {"iou2d": "same", "mask_iou": "kept", "voxel_iou": "kept"}


def test_a_pair_only_depth_separates() -> None:
    """Track clouds from earlier frames (track_cloud last_observed): the other person's last mask covers the
    detection's pixels exactly, 3 m behind it; its own track's mask lies a little to the left, at its
    depth. Box and mask IoU give the object away, only voxel IoU keeps it."""
    detection = ((60.0, 100.0), band(60, 100), 5.0)
    own = ((55.0, 95.0), band(55, 95), 5.0)
    other = ((60.0, 100.0), band(60, 100), 8.0)
    stage = high_stage(detection, [own, other])
    assert stage.cues["mask_iou"][0, 1] == 1.0 and stage.cues["voxel_iou"][0, 1] == 0.0
    assert verdicts(stage) == {"iou2d": "same", "mask_iou": "same", "voxel_iou": "kept"}


def test_a_pair_nothing_separates() -> None:
    """The other track is nearer the detection in the image and in depth: no cue keeps the object."""
    detection = ((60.0, 100.0), band(60, 100), 5.0)
    own = ((40.0, 80.0), band(40, 80), 7.0)
    other = ((58.0, 98.0), band(58, 98), 5.0)
    got = verdicts(high_stage(detection, [own, other]))
    assert got == dict.fromkeys(("iou2d", "mask_iou", "voxel_iou"), "same")


def test_a_cue_the_stage_has_no_matrix_of_is_unknown_and_a_birth_is_born_again() -> None:
    tracks = [((40.0, 80.0), band(40, 80), 7.0), ((58.0, 98.0), band(58, 98), 5.0)]
    stage = high_stage(((60.0, 100.0), band(60, 100), 5.0), tracks)
    del stage.cues["voxel_iou"]
    assert verdict([stage], cue="voxel_iou", config=NO_APPEARANCE, **SWITCH) == "unknown"
    far = high_stage(((200.0, 240.0), band(200, 240), 5.0), tracks)  # overlaps no track: born again
    assert verdict([far], "birth", 0, 1, 3, "iou2d", NO_APPEARANCE) == "same"
