"""measure_objects (the compiled walk over every object's pixels) against the definition written out per
object in numpy: the object's lattice pixels (mask_pixels / box_pixels), the valid ones back-projected by
tests/helpers/geometry.backproject, their mean depth, and the cloud's bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers.geometry import backproject
from tests.helpers.masks import box_pixels, mask_pixels
from tracker.clouds import measure_objects
from tracker.depth_units import valid_depth
from tracker.geometry import Camera
from tracker.masks import InstanceMask
from tracker.measurement import own_or_empty

HEIGHT, WIDTH = 90, 120
CAMERA = Camera(fx=110.0, fy=97.5, cx=61.3, cy=44.8)


def depth_map(rng: np.random.Generator) -> np.ndarray:
    """Depths of 0.5-20 with holes of every kind the units treat differently: 0, negative, NaN, inf."""
    depth = rng.uniform(0.5, 20.0, (HEIGHT, WIDTH)).astype(np.float32)
    holes = rng.random((HEIGHT, WIDTH))
    depth[holes < 0.04] = 0.0
    depth[(holes >= 0.04) & (holes < 0.06)] = -1.0
    depth[(holes >= 0.06) & (holes < 0.08)] = np.nan
    depth[(holes >= 0.08) & (holes < 0.09)] = np.inf
    return depth


def objects(rng: np.random.Generator, count: int) -> tuple[np.ndarray, list[InstanceMask | None]]:
    """Boxes (some reaching past the image) with a random blob mask each, or None (the box itself)."""
    boxes, masks = [], []
    for _ in range(count):
        x0, y0 = rng.uniform(-20, WIDTH - 5), rng.uniform(-20, HEIGHT - 5)
        box = np.array([x0, y0, x0 + rng.uniform(1, 50), y0 + rng.uniform(1, 60)])
        boxes.append(box)
        if rng.random() < 0.3:
            masks.append(None)
            continue
        # A crop that may start off the image, as a segmenter's crop of a box at the border can.
        top, left = int(np.floor(box[1])), int(np.floor(box[0]))
        bitmap = rng.random((int(box[3] - box[1]) + 1, int(box[2] - box[0]) + 1)) < rng.uniform(0.2, 1.0)
        masks.append(InstanceMask(left, top, bitmap))
    return np.array(boxes).reshape(-1, 4), masks


def expected(depth, unit, boxes, masks, stride, box_centre):
    """Per object: pixels on the lattice, valid depths' mean (NaN if none) and the back-projected cloud."""
    pixels, depths, clouds = [], [], []
    for box, mask in zip(boxes, masks, strict=True):
        if mask is None:
            rows, cols = box_pixels(box, (HEIGHT, WIDTH), stride)
        else:
            rows, cols = mask_pixels(mask, (HEIGHT, WIDTH), stride)
        z = depth[rows, cols]
        valid = valid_depth(z, unit)
        pixels.append(rows.size)
        depths.append(float(z[valid].astype(np.float64).mean()) if valid.any() else np.nan)
        centre = ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0) if box_centre else None
        clouds.append(backproject(depth, rows, cols, CAMERA, centre, unit))
    return pixels, depths, clouds


@given(
    st.integers(0, 10_000),
    st.integers(0, 12),
    st.sampled_from(["m", "relative255"]),
    st.integers(1, 4),
    st.booleans(),
)
@settings(max_examples=60, deadline=None)
def test_depths_clouds_and_bounds_match_the_per_object_definition(
    seed, count, unit, stride, box_centre
) -> None:
    rng = np.random.default_rng(seed)
    depth = depth_map(rng)
    boxes, masks = objects(rng, count)
    depths, clouds, pixels = measure_objects(
        depth,
        unit,
        CAMERA,
        boxes,
        masks,
        build_clouds=True,
        box_centre_principal_point=box_centre,
        stride=stride,
    )
    want_pixels, want_depths, want_clouds = expected(depth, unit, boxes, masks, stride, box_centre)
    assert pixels.tolist() == want_pixels
    np.testing.assert_allclose(depths, want_depths, rtol=1e-12, equal_nan=True)
    assert clouds is not None and len(clouds) == count
    for k, cloud in enumerate(want_clouds):
        # The same arithmetic as numpy's back-projection, so the same float32 points to the bit.
        np.testing.assert_array_equal(clouds.cloud(k), cloud)
        if cloud.size:
            np.testing.assert_array_equal(clouds.lows[k], cloud.min(axis=0))
            np.testing.assert_array_equal(clouds.highs[k], cloud.max(axis=0))
        else:
            assert np.isinf(clouds.lows[k]).all() and np.isinf(clouds.highs[k]).all()
    np.testing.assert_array_equal(clouds.columns, clouds.points.T)


@pytest.mark.parametrize("unit", ["m", "relative255"])
def test_without_clouds_the_depths_and_pixels_are_the_same(unit: str) -> None:
    rng = np.random.default_rng(4)
    depth = depth_map(rng)
    boxes, masks = objects(rng, 8)
    with_clouds = measure_objects(depth, unit, CAMERA, boxes, masks, build_clouds=True, stride=2)
    without = measure_objects(depth, unit, None, boxes, masks, build_clouds=False, stride=2)
    assert without.clouds is None
    np.testing.assert_array_equal(without.depths, with_clouds.depths)
    np.testing.assert_array_equal(without.pixels, with_clouds.pixels)


def test_no_objects_and_clouds_without_a_camera() -> None:
    depth = np.ones((HEIGHT, WIDTH), np.float32)
    none = measure_objects(depth, "m", CAMERA, np.zeros((0, 4)), [], build_clouds=True)
    assert none.depths.size == 0 and none.clouds is not None and len(none.clouds) == 0
    with pytest.raises(ValueError, match="camera"):
        measure_objects(depth, "m", None, np.array([[0.0, 0, 5, 5]]), [None], build_clouds=True)


def test_shared_pixels_count_what_two_crops_both_cover() -> None:
    shape = (40, 60)
    mine, left, apart = (np.zeros(shape, bool) for _ in range(3))
    mine[5:30, 10:40] = True
    mine[12, 15] = False
    left[0:40, 0:20] = True
    apart[0:3, 50:60] = True
    masks = [InstanceMask.from_full(m) for m in (mine, left, apart)]
    assert masks[0].shared_pixels(masks[1]) == masks[1].shared_pixels(masks[0]) == 25 * 10 - 1
    assert masks[0].shared_pixels(masks[2]) == 0
    assert masks[0].shared_pixels(masks[0]) == masks[0].area


def test_a_prompted_mask_that_is_a_matched_detection_is_left_empty() -> None:
    shape = (40, 60)
    prompted, occluder, neighbour = (np.zeros(shape, bool) for _ in range(3))
    prompted[10:30, 10:30] = True  # 400 pixels
    occluder[10:30, 5:21] = True  # 220 of them: more than half
    neighbour[10:30, 10:20] = True  # 200: exactly half, not more
    mask = InstanceMask.from_full(prompted)
    assert own_or_empty(mask, [InstanceMask.from_full(occluder)]).area == 0
    assert own_or_empty(mask, [InstanceMask.from_full(neighbour)]) is mask
    # Each matched detection is judged alone: two halves of it are two other people, not one.
    halves = [InstanceMask.from_full(neighbour), InstanceMask.from_full(prompted & ~neighbour)]
    assert own_or_empty(mask, halves) is mask
