"""Back-projection written out per pixel in numpy: the definition that tracker.clouds.measure_objects
(the compiled walk of tracker.cloud_kernels) is tested against, and a way for tests to lift rendered
depth into 3D."""

from __future__ import annotations

import numpy as np

from tracker.depth_units import DepthUnit, valid_depth
from tracker.geometry import Camera


def backproject(
    depth: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    camera: Camera,
    principal_point: tuple[float, float] | None = None,
    unit: DepthUnit = "m",
) -> np.ndarray:
    """Back-project the given pixels with valid depth (in `unit`) into camera-frame points (M, 3), float32.

    principal_point overrides the camera's (cx, cy); the paper's formula literally uses the box centre.
    """
    z = depth[rows, cols]
    keep = valid_depth(z, unit)
    rows, cols, z64 = rows[keep], cols[keep], z[keep].astype(np.float64)
    cx, cy = (camera.cx, camera.cy) if principal_point is None else principal_point
    # Pixel centres (col + 0.5, row + 0.5); tracker.cloud_kernels does the same arithmetic per pixel.
    points = np.empty((z64.size, 3), np.float32)
    points[:, 0] = (cols + 0.5 - cx) * z64 / camera.fx
    points[:, 1] = (rows + 0.5 - cy) * z64 / camera.fy
    points[:, 2] = z64
    return points
