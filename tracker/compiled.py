"""Loading the tracker's compiled kernels before the first frame, so that a run's frames/s times frames.

numba compiles `cloud_kernels`, `voxel_kernels` and `mask_kernels` on a fresh checkout (about 7 s) and
later processes load them from its cache (about 0.7 s, most of it importing numba). Left to the first
call, that time would land in the first frame's stages and in the tracker's frames/s; a run loads them
up front and reports it as start-up. Each kernel is reached through the public function that calls it,
on a tiny input, so the version loaded is the one (argument types) the tracker uses.
"""

from __future__ import annotations

import time

import numpy as np

from tracker.clouds import measure_objects
from tracker.geometry import Camera
from tracker.mask_iou import PixelSets, mask_iou_matrix
from tracker.voxels import occupied_voxel_counts, voxel_iou_matrix


def load_kernels() -> float:
    """Load (or, the first time, compile) every compiled kernel; returns the seconds it took."""
    started = time.perf_counter()
    depth = np.ones((4, 4), np.float32)
    boxes = np.array([[0.0, 0.0, 2.0, 2.0]])
    _, clouds, _ = measure_objects(depth, "m", Camera(2.0, 2.0, 2.0, 2.0), boxes, [None], build_clouds=True)
    assert clouds is not None
    voxel_iou_matrix(clouds, clouds, 0.2)
    occupied_voxel_counts(clouds, 0.2)
    pixels = PixelSets.of(boxes, [None], (4, 4))
    mask_iou_matrix(pixels, pixels)
    return time.perf_counter() - started
