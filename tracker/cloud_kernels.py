"""Compiled loop that turns every object's lattice pixels into its mean depth and its point cloud.

A frame's objects cover hundreds of thousands of pixels; in numpy each pixel went through some twenty
whole-array passes (pixel lists, owners, gathers, validity, sums, back-projection, bounds). Here each
object's window is walked once to count and once to back-project, in the arithmetic numpy used, so the
depths, points and bounds are the same to the bit (tests compare with the per-object definition).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def measure_windows(
    depth: np.ndarray,
    relative: bool,
    bits: np.ndarray,
    windows: np.ndarray,
    stride: int,
    most_pixels: int,
    focal: tuple[float, float],
    centres: np.ndarray,
    build_clouds: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per object k, windows[k] = (row0, col0, rows, cols, first bit or -1 for a whole box): pixels
    (row0 + r * stride, col0 + c * stride) for the r < rows, c < cols whose bit is set in `bits` (the
    object's window in raster order from its first bit), or all of them for a whole box; most_pixels
    bounds their total.

    Returns the pixels (N,), the offsets (N + 1,) of the valid ones (valid depth), their depth sums
    (N,) float64 in raster order, and, if build_clouds, their points as (3, P) float32 rows
    back-projected at the pixel centres through focal (fx, fy) and centres[k] (cx, cy)."""
    count = windows.shape[0]
    pixels = np.zeros(count, np.int64)
    offsets = np.zeros(count + 1, np.int64)
    sums = np.zeros(count, np.float64)
    # Room for every pixel, trimmed at the end: cheaper than a second walk to count the valid ones.
    columns = np.empty((3, most_pixels if build_clouds else 0), np.float32)
    point = 0
    for k in range(count):
        row0, col0, rows, cols, first = windows[k]
        cx, cy = centres[k, 0], centres[k, 1]
        for r in range(rows):
            row = row0 + r * stride
            line = depth[row]
            for c in range(cols):
                if first >= 0 and not bits[first + r * cols + c]:
                    continue
                pixels[k] += 1
                z = line[col0 + c * stride]
                if not (np.isfinite(z) and (z >= 0 if relative else z > 0)):  # depth_units.valid_depth
                    continue
                sums[k] += z
                if build_clouds:
                    z64 = np.float64(z)
                    # tests/helpers/geometry.backproject's order: (u + 0.5 - cx) * z / fx, rounded to float32.
                    columns[0, point] = np.float32(
                        (np.float64(col0 + c * stride) + 0.5 - cx) * z64 / focal[0]
                    )
                    columns[1, point] = np.float32((np.float64(row) + 0.5 - cy) * z64 / focal[1])
                    columns[2, point] = z
                point += 1
        offsets[k + 1] = point
    if build_clouds and point < columns.shape[1]:
        columns = columns[:, :point].copy()
    return pixels, offsets, sums, columns
