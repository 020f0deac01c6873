"""Mask IoU: hand-computed cases, a per-pixel reference on random masks, and its equality with voxel IoU
where both count the same pixels (a flat depth plane, voxels smaller than a pixel's footprint)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracker.clouds import measure_objects
from tracker.geometry import Camera
from tracker.mask_iou import PixelSets, mask_iou_matrix
from tracker.masks import InstanceMask
from tracker.voxels import voxel_iou_matrix

SHAPE = (40, 60)


def square(top: int, left: int, size: int) -> InstanceMask:
    full = np.zeros(SHAPE, bool)
    full[top : top + size, left : left + size] = True
    return InstanceMask.from_full(full)


def pixel_sets(
    masks: list[InstanceMask | None], boxes: np.ndarray | None = None, stride: int = 1
) -> PixelSets:
    boxes = np.zeros((len(masks), 4)) if boxes is None else boxes
    return PixelSets.of(boxes, masks, SHAPE, stride)


def test_identical_masks_are_1_disjoint_0_and_partial_overlaps_as_counted_by_hand() -> None:
    a = pixel_sets([square(0, 0, 4), square(10, 10, 4)])
    b = pixel_sets([square(0, 0, 4), square(0, 2, 4), square(20, 30, 5)])
    got = mask_iou_matrix(a, b)
    # (0,0,4) vs (0,2,4): 4 rows x 2 shared columns = 8 pixels of a union of 16 + 16 - 8 = 24.
    expected = np.array([[1.0, 8 / 24, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(got, expected)


def test_a_box_is_its_pixels_whose_centres_lie_inside_it() -> None:
    boxes = np.array([[0.0, 0.0, 4.0, 4.0], [1.6, 0.0, 4.0, 4.0]])  # the second: columns 2 and 3
    got = mask_iou_matrix(pixel_sets([None, None], boxes), pixel_sets([square(0, 0, 4)]))
    np.testing.assert_array_equal(got, [[1.0], [8 / 16]])


def test_an_empty_mask_has_iou_0_with_everything_itself_included() -> None:
    empty = InstanceMask(0, 0, np.zeros((0, 0), bool))
    got = mask_iou_matrix(pixel_sets([empty, square(0, 0, 3)]), pixel_sets([empty, square(0, 0, 3)]))
    np.testing.assert_array_equal(got, [[0.0, 0.0], [0.0, 1.0]])


def test_on_a_coarser_lattice_only_its_pixels_count() -> None:
    # Stride 2: rows and columns 0, 2, 4, ... A 4x4 square at (0, 0) holds 2x2 lattice pixels; shifted by
    # one column it holds columns 2 and 4 of rows 0 and 2: one lattice column shared of three.
    a, b = square(0, 0, 4), square(0, 1, 4)
    got = mask_iou_matrix(pixel_sets([a], stride=2), pixel_sets([b], stride=2))
    np.testing.assert_array_equal(got, [[2 / 6]])


def random_masks(seed: int, count: int) -> list[InstanceMask]:
    rng = np.random.default_rng(seed)
    masks = []
    for _ in range(count):
        top, left = rng.integers(-5, SHAPE[0]), rng.integers(-5, SHAPE[1])
        blob = rng.random((int(rng.integers(1, 20)), int(rng.integers(1, 25)))) < 0.7
        masks.append(InstanceMask(int(left), int(top), blob))
    return masks


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), stride=st.sampled_from([1, 2, 3]))
def test_equals_the_per_pixel_definition_on_random_masks(seed: int, stride: int) -> None:
    a, b = random_masks(seed, 6), random_masks(seed + 1, 5)
    lattice = np.zeros(SHAPE, bool)
    lattice[::stride, ::stride] = True
    full_a = [m.to_full(SHAPE) & lattice for m in a]
    full_b = [m.to_full(SHAPE) & lattice for m in b]
    expected = np.zeros((len(a), len(b)))
    for i, x in enumerate(full_a):
        for j, y in enumerate(full_b):
            union = np.count_nonzero(x | y)
            expected[i, j] = np.count_nonzero(x & y) / union if union else 0.0
    got = mask_iou_matrix(pixel_sets(a, stride=stride), pixel_sets(b, stride=stride))
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("depth_m", [2.0, 7.5])
def test_equals_voxel_iou_on_a_flat_plane_with_voxels_below_a_pixels_footprint(depth_m: float) -> None:
    """Every valid pixel is one point of the plane; points of neighbouring pixels lie depth / f apart,
    so voxels of half that edge hold one point each and the two cues count the same pixels."""
    camera = Camera(fx=500.0, fy=500.0, cx=30.0, cy=20.0)
    depth = np.full(SHAPE, depth_m, np.float32)
    a, b = random_masks(3, 6), random_masks(4, 6)
    clouds = [
        measure_objects(depth, "m", camera, np.zeros((len(m), 4)), m, build_clouds=True).clouds
        for m in (a, b)
    ]
    assert clouds[0] is not None and clouds[1] is not None
    voxel = voxel_iou_matrix(clouds[0], clouds[1], 0.5 * depth_m / camera.fx)
    mask = mask_iou_matrix(pixel_sets(a), pixel_sets(b))
    assert np.count_nonzero(mask) >= 3  # the random masks overlap: something was compared
    np.testing.assert_array_equal(voxel, mask)
