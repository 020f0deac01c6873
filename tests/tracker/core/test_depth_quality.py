"""The depth-quality diagnostic of voxel runs (FrameResult.clouds) on a hand-built scene whose numbers are
counted here independently: pixels and their valid depth, voxels each object occupies (a Python set of
floor(p / size) cells), and the overlapping pairs whose voxel IoU is exactly 0 or exactly 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.cloud_stats import CloudStats
from tracker.config import GRASPTRACK
from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.masks import InstanceMask

HEIGHT, WIDTH = 40, 60
CAMERA = Camera(fx=100.0, fy=100.0, cx=30.0, cy=20.0)
A, B, C = [0, 0, 10, 20], [40, 10, 50, 30], [6, 0, 16, 20]
"""A near (5.1 m); B far (8.3 m) with a 2 x 5 hole of invalid depth; C behind A (19.7 m), overlapping it."""
CONFIG = GRASPTRACK.replace(appearance=False, voxel_size=0.2)


def depth_map() -> np.ndarray:
    depth = np.full((HEIGHT, WIDTH), np.nan, np.float32)
    depth[0:20, 6:16] = 19.7  # C, behind
    depth[0:20, 0:10] = 5.1  # A, in front of C
    depth[10:30, 40:50] = 8.3
    depth[12:14, 42:47] = np.nan  # B's hole
    return depth


def box_mask(box: list[int]) -> InstanceMask:
    return InstanceMask.from_box(np.array(box, float), (HEIGHT, WIDTH))


def visible_c() -> InstanceMask:
    return InstanceMask(10, 0, np.ones((20, 6), bool))  # C's pixels not covered by A


def frame(boxes: list[list[int]], masks: list[InstanceMask]) -> FrameInputs:
    dets = np.array([[*b, 0.9] for b in boxes], float)

    def prompts(prompt_boxes: np.ndarray) -> list[InstanceMask]:
        return [InstanceMask.from_box(b, (HEIGHT, WIDTH)) for b in prompt_boxes]

    return FrameInputs(dets, depth_map(), "m", masks, None, CAMERA, prompts)


def occupied(mask: InstanceMask, size: float) -> int:
    """Voxels of the mask's valid pixels on the cloud's own grid (anchored at its min corner, as voxel
    IoU's pair grids are), counted with a set of cells, one point at a time in float32 as the clouds."""
    depth = depth_map()
    points = []
    for r, c in zip(*np.nonzero(mask.to_full((HEIGHT, WIDTH))), strict=True):
        z = float(depth[r, c])
        if math.isfinite(z):
            x, y = (c + 0.5 - CAMERA.cx) * z / CAMERA.fx, (r + 0.5 - CAMERA.cy) * z / CAMERA.fy
            points.append(np.array([x, y, z], np.float32))
    low = np.min(points, axis=0)
    return len({tuple(int(v) for v in (p - low) / np.float32(size)) for p in points})


def test_the_diagnostic_counts_a_hand_built_scene() -> None:
    tracker = GraspTracker(CONFIG)
    first = tracker.update(frame([A, B], [box_mask(A), box_mask(B)]))
    assert first.clouds == CloudStats(
        detections=2,
        empty_detections=0,
        tracks=0,
        empty_tracks=0,
        pixels=200 + 200,
        valid_pixels=200 + 200 - 10,
        occupied_voxels=(occupied(box_mask(A), 0.2), occupied(box_mask(B), 0.2)),
    )
    # Frame 2: A and B again, C appears behind A. Pairs with overlapping boxes and both clouds: (A, A's
    # track) and (B, B's track), identical clouds: IoU exactly 1; (C, A's track): boxes overlap, C is
    # 14.6 m behind A: IoU exactly 0. (C, B's track) and (A, B's track) do not overlap in 2D.
    second = tracker.update(frame([A, B, C], [box_mask(A), box_mask(B), visible_c()]))
    stats = second.clouds
    assert (stats.detections, stats.tracks, stats.empty_detections, stats.empty_tracks) == (3, 2, 0, 0)
    assert (stats.pairs, stats.pairs_zero, stats.pairs_one) == (3, 1, 2)
    assert stats.occupied_voxels == tuple(occupied(m, 0.2) for m in (box_mask(A), box_mask(B), visible_c()))
    assert stats.pixels == 200 + 200 + 120 and stats.valid_pixels == 510
    total = first.clouds + second.clouds
    assert total.depth_validity == pytest.approx((390 + 510) / 920)
    assert total.degenerate_share == 1.0 and total.pairs == 3
    assert not total.degenerate()  # too few pairs to judge


def test_degenerate_needs_enough_pairs_and_says_why() -> None:
    flat = CloudStats(10, 0, 10, 0, 100, 100, pairs=25, pairs_zero=12, pairs_one=9, occupied_voxels=(9,) * 10)
    assert flat.degenerate_share == pytest.approx(21 / 25) and flat.degenerate()
    coarse = CloudStats(
        10, 0, 10, 0, 100, 100, pairs=25, pairs_zero=1, pairs_one=1, occupied_voxels=(3,) * 10
    )
    assert coarse.degenerate()
    fine = CloudStats(10, 0, 10, 0, 100, 90, pairs=25, pairs_zero=2, pairs_one=2, occupied_voxels=(40,) * 10)
    assert not fine.degenerate()
    assert fine.describe() == (
        "empty clouds 0 of 10 detections, 0 of 10 tracks; depth valid 90.0 %; median 40 voxels per object; "
        "overlapping pairs 25: 8 % at voxel IoU 0, 8 % at 1"
    )


def test_2d_runs_have_no_diagnostic() -> None:
    result = GraspTracker(CONFIG.replace(association="iou2d")).update(frame([A], [box_mask(A)]))
    assert result.clouds is None
