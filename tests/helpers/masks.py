"""An object's lattice pixels as row and column index arrays: the per-object definition that the compiled
cloud walk is tested against (tracker.clouds reads the same windows, tracker.masks.mask_window and
box_window, without listing pixels)."""

from __future__ import annotations

import numpy as np

from tracker.masks import InstanceMask, box_window, mask_window


def mask_pixels(
    mask: InstanceMask, image_shape: tuple[int, int], stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the mask's pixels inside the image that lie on the frame lattice (rows
    and columns divisible by stride), in raster order. Work is proportional to the sample, not the mask."""
    row0, col0, window = mask_window(mask, image_shape, stride)
    rows, cols = np.nonzero(window)
    return rows * stride + row0, cols * stride + col0


def box_pixels(
    box: np.ndarray, image_shape: tuple[int, int], stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the pixels whose centres lie inside an x1, y1, x2, y2 box, on the frame
    lattice (rows and columns divisible by stride), clipped to the image, in raster order."""
    row0, col0, rows, cols = box_window(box, image_shape, stride)
    r, c = np.mgrid[row0 : row0 + rows * stride : stride, col0 : col0 + cols * stride : stride]
    return r.ravel(), c.ravel()
