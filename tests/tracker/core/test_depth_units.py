"""Depth in the paper's units: relative depth in [0, 255] keeps its nearest pixel, the voxel size follows
the depth's unit, and the cache stores both units as they are, the nearest pixel included."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import CAMERA, HEIGHT, WIDTH
from tracker.clouds import measure_objects
from tracker.config import GRASPTRACK
from tracker.depth_units import valid_depth
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.masks import InstanceMask
from tracker.perception.cache import decode_depth, encode_depth
from tracker.perception.depth_anything import inverted_minmax


def test_valid_depth_per_unit() -> None:
    z = np.array([-1.0, 0.0, 0.5, np.nan, np.inf], np.float32)
    assert valid_depth(z, "m").tolist() == [False, False, True, False, False]
    assert valid_depth(z, "relative255").tolist() == [False, True, True, False, False]


def test_the_nearest_object_of_a_relative_map_keeps_its_cloud() -> None:
    """Inverted min-max makes the nearest pixel exactly 0; it is depth, not a hole."""
    disparity = np.full((HEIGHT, WIDTH), 0.1, np.float32)
    disparity[100:200, 40:80] = 1.0  # the nearest person: the frame's largest disparity
    disparity[60:140, 200:230] = 0.5
    relative = inverted_minmax(disparity)
    assert relative[150, 60] == 0.0
    masks = [InstanceMask.from_full(relative == 0.0), InstanceMask.from_full(disparity == 0.5)]
    boxes = np.array([[40.0, 100.0, 80.0, 200.0], [200.0, 60.0, 230.0, 140.0]])
    depths, clouds, _ = measure_objects(relative, "relative255", CAMERA, boxes, masks, build_clouds=True)
    assert clouds is not None and clouds.sizes.tolist() == [40 * 100, 30 * 80]
    assert depths[0] == 0.0 and depths[1] == pytest.approx(255 * 0.5 / 0.9, rel=1e-5)
    # In metres a zero would be invalid: the same map read as metres loses the first object.
    _, metric, _ = measure_objects(relative, "m", CAMERA, boxes, masks, build_clouds=True)
    assert metric is not None and metric.sizes[0] == 0


def test_cache_keeps_relative_zero_and_leaves_metric_zero_to_the_tracker() -> None:
    """The cache stores depth as it is; which pixels are valid is the unit's rule (valid_depth)."""
    depths = np.array([[0.0, 0.001, 127.3, 255.0, np.nan, 70.0]], np.float32)
    decoded = decode_depth(encode_depth(depths))
    assert decoded.view(np.uint32).tolist() == depths.view(np.uint32).tolist()
    assert valid_depth(decoded, "relative255")[0].tolist() == [True] * 4 + [False, True]
    assert valid_depth(decoded, "m")[0].tolist() == [False] + [True] * 3 + [False, True]


def test_unknown_depth_unit_is_refused() -> None:
    with pytest.raises(ValueError, match="depth_unit must be one of m, relative255"):
        FrameInputs(np.empty((0, 5)), np.ones((4, 4), np.float32), "mm")  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 0.0, -0.4, 1e-300])
def test_voxel_size_must_be_a_real_length(bad: float) -> None:
    with pytest.raises(ValueError, match="voxel_size"):
        GRASPTRACK.replace(voxel_size=bad)


def test_a_track_born_without_depth_starts_at_the_median_of_the_frames_valid_depth() -> None:
    """No valid depth under the detection (an empty mask): its track's depth starts at the frame's median
    depth, counted over what is valid in the frame's unit, so a relative map's nearest pixels (0) count."""
    depth = np.zeros((HEIGHT, WIDTH), np.float32)
    depth[:, WIDTH // 3 : 2 * WIDTH // 3] = 100.0
    depth[:, 2 * WIDTH // 3 :] = 200.0
    empty = InstanceMask(0, 0, np.zeros((0, 0), bool))
    inputs = FrameInputs(
        np.array([[10.0, 10.0, 50.0, 90.0, 0.9]]), depth, "relative255", [empty], camera=CAMERA
    )
    tracker = GraspTracker(GRASPTRACK.replace(appearance=False))
    tracker.update(inputs)
    (track,) = tracker.tracks
    assert track.kf.x[4] == pytest.approx(100.0)  # the median with the zeros; 150 without them
