"""Clouds of one frame share pixels: every object is sampled on one lattice anchored at pixel (0, 0), so
the same pixel is the same 3D point in a detection's cloud and in a track's, and voxel IoU behaves like
a depth-aware mask IoU at any voxel size (the fidelity issue's sweep: 0.02 to 0.8 in the depth's unit)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.masks import box_pixels, mask_pixels
from tracker.clouds import measure_objects
from tracker.geometry import Camera
from tracker.masks import InstanceMask
from tracker.voxels import voxel_iou_matrix

HEIGHT, WIDTH = 240, 320
CAMERA = Camera(fx=300.0, fy=300.0, cx=160.0, cy=120.0)
VOXEL_SIZES_M = (0.02, 0.05, 0.1, 0.2, 0.4, 0.8)


def person_mask(dx: int = 0, dy: int = 0) -> InstanceMask:
    """An upright ellipse, 60 x 160 px, like a pedestrian's mask; shifted by (dx, dy) pixels."""
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    inside = ((cols + 0.5 - 150 - dx) / 30) ** 2 + ((rows + 0.5 - 120 - dy) / 80) ** 2 <= 1
    return InstanceMask.from_full(inside)


def depth_map() -> np.ndarray:
    """A person-like surface at about 6 m: rounded across (nearer in the middle), tilted down the body."""
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    return (6.0 + 0.15 * ((cols - 150) / 30) ** 2 + 0.002 * (rows - 120)).astype(np.float32)


def clouds(masks: list[InstanceMask], stride: int):
    boxes = np.array([[0.0, 0.0, WIDTH, HEIGHT]] * len(masks))
    _, cloud_set, _ = measure_objects(
        depth_map(), "m", CAMERA, boxes, masks, build_clouds=True, stride=stride
    )
    assert cloud_set is not None
    return cloud_set


@pytest.mark.parametrize("stride", [1, 2, 3, 5])
def test_pixels_lie_on_one_frame_lattice(stride: int) -> None:
    for dx in (0, 1, 2, 7):
        rows, cols = mask_pixels(person_mask(dx, dx), (HEIGHT, WIDTH), stride)
        assert rows.size and (rows % stride == 0).all() and (cols % stride == 0).all()
    rows, cols = box_pixels(np.array([3.7, 11.2, 40.1, 90.0]), (HEIGHT, WIDTH), stride)
    assert (rows % stride == 0).all() and (cols % stride == 0).all()
    assert rows.min() == -(-11 // stride) * stride  # the first lattice row at or below the box's first pixel


@pytest.mark.parametrize("stride", [1, 3])
def test_a_shared_pixel_is_the_same_point_in_both_clouds(stride: int) -> None:
    pair = clouds([person_mask(), person_mask(5, 3)], stride)
    a, b = (set(map(tuple, pair.cloud(i).tolist())) for i in range(2))
    rows_a, cols_a = mask_pixels(person_mask(), (HEIGHT, WIDTH), stride)
    rows_b, cols_b = mask_pixels(person_mask(5, 3), (HEIGHT, WIDTH), stride)
    shared_pixels = set(zip(rows_a.tolist(), cols_a.tolist(), strict=True)) & set(
        zip(rows_b.tolist(), cols_b.tolist(), strict=True)
    )
    assert len(a & b) == len(shared_pixels) > 0


@pytest.mark.parametrize("stride", [1, 2, 4])
@pytest.mark.parametrize("voxel_size", VOXEL_SIZES_M)
def test_identical_masks_have_voxel_iou_exactly_one(stride: int, voxel_size: float) -> None:
    pair = clouds([person_mask(), person_mask()], stride)
    assert voxel_iou_matrix(pair.subset([0]), pair.subset([1]), voxel_size)[0, 0] == 1.0


@pytest.mark.parametrize("stride", [1, 2, 4])
def test_voxel_iou_degrades_smoothly_with_the_shift_at_every_voxel_size(stride: int) -> None:
    """Shifting one mask by 0..12 px lowers the voxel IoU step by step; a shift of one pixel leaves a
    high IoU at 0.02 m as at 0.4 m (sampling grids anchored per object made it collapse at fine voxels:
    a mask one pixel over shared no sample with the other)."""
    shifts = (0, 1, 2, 4, 8, 12)
    cloud_set = clouds([person_mask()] + [person_mask(s, 0) for s in shifts], stride)
    for voxel_size in VOXEL_SIZES_M:
        ious = voxel_iou_matrix(
            cloud_set.subset([0]), cloud_set.subset(range(1, len(shifts) + 1)), voxel_size
        )[0]
        assert ious[0] == 1.0
        assert (np.diff(ious) <= 1e-9).all(), (voxel_size, ious.round(3))
        assert ious[shifts.index(1)] > 0.6, (voxel_size, ious.round(3))
        if voxel_size <= 0.2:  # finer than the 12 px shift (0.24 m at 6 m): it must show
            assert ious[-1] < ious[shifts.index(2)], (voxel_size, ious.round(3))


def test_mean_depth_uses_the_same_lattice_as_the_cloud() -> None:
    boxes = np.array([[0.0, 0.0, WIDTH, HEIGHT]])
    depth = depth_map()
    for stride in (1, 3):
        depths, cloud_set, _ = measure_objects(
            depth, "m", CAMERA, boxes, [person_mask()], build_clouds=True, stride=stride
        )
        rows, cols = mask_pixels(person_mask(), (HEIGHT, WIDTH), stride)
        assert cloud_set.cloud(0).shape[0] == rows.size
        assert depths[0] == pytest.approx(float(depth[rows, cols].astype(np.float64).mean()), rel=1e-12)
