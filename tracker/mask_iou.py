"""Mask IoU: the 2D IoU of two objects' pixel sets, the control for what voxel IoU adds beyond the mask.

An object's pixels are its mask (or its box, with box projection) on the frame's lattice, exactly the
pixels its point cloud is built from (tracker.masks), whatever the depth there. So on a flat depth
plane, with voxels smaller than a pixel's footprint, voxel IoU and mask IoU count the same pixels and
are equal; any difference between the two cues elsewhere is what depth adds.

IoU = |A and B| / |A or B| over the pixel sets; an empty set has IoU 0 with everything. Pairs whose
windows do not overlap share no pixel and stay 0 without being walked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tracker.masks import InstanceMask, lattice_windows


@dataclass(frozen=True)
class PixelSets:
    """Objects' pixel sets on one frame lattice: windows[i] = (row0, col0, rows, cols, first bit or -1 for
    a whole box) into `bits` (every mask window's bits end to end), `areas[i]` the pixels set i holds."""

    bits: np.ndarray
    windows: np.ndarray
    areas: np.ndarray
    stride: int

    @classmethod
    def of(
        cls,
        boxes: np.ndarray,
        masks: Sequence[InstanceMask | None],
        image_shape: tuple[int, int],
        stride: int = 1,
    ) -> PixelSets:
        """The pixels of each object: its mask, or its x1, y1, x2, y2 box where the mask is None."""
        bits, windows = lattice_windows(boxes, masks, image_shape, stride)
        areas = windows[:, 2] * windows[:, 3]
        masked = np.flatnonzero(windows[:, 4] >= 0)
        if masked.size:
            # Each mask window's set bits: a cumulative count read at the window's ends.
            counts = np.concatenate([[0], np.cumsum(bits, dtype=np.int64)])
            starts = windows[masked, 4]
            areas[masked] = counts[starts + areas[masked]] - counts[starts]
        return cls(bits, windows, areas, stride)

    @classmethod
    def empty(cls, count: int = 0, stride: int = 1) -> PixelSets:
        windows = np.zeros((count, 5), np.int64)
        windows[:, 4] = -1
        return cls(np.zeros(0, bool), windows, np.zeros(count, np.int64), stride)

    def __len__(self) -> int:
        return self.windows.shape[0]

    def subset(self, indices: np.ndarray | Sequence[int]) -> PixelSets:
        """The sets at the given indices, in that order (the bits are shared, not copied)."""
        indices = np.asarray(indices, dtype=np.int64)
        return PixelSets(self.bits, self.windows[indices], self.areas[indices], self.stride)

    def placed(self, rows: np.ndarray, count: int) -> PixelSets:
        """These sets as rows `rows` of `count` sets, the others empty."""
        windows = np.zeros((count, 5), np.int64)
        windows[:, 4] = -1
        areas = np.zeros(count, np.int64)
        windows[rows], areas[rows] = self.windows, self.areas
        return PixelSets(self.bits, windows, areas, self.stride)


def mask_iou_matrix(a: PixelSets, b: PixelSets) -> np.ndarray:
    """(A, B) IoU of the pixel sets of a and b (both on the same frame lattice)."""
    from tracker import mask_kernels  # numba loads in about 0.5 s: only when masks are compared

    if a.stride != b.stride:
        raise ValueError(f"pixel sets on different lattices (strides {a.stride} and {b.stride})")
    result = np.zeros((len(a), len(b)))
    if not len(a) or not len(b):
        return result
    ia, ib = _overlapping_windows(a, b)
    if ia.size == 0:
        return result
    shared = mask_kernels.shared_pixels(a.bits, a.windows, b.bits, b.windows, a.stride, ia, ib)
    union = a.areas[ia] + b.areas[ib] - shared
    result[ia, ib] = shared / union
    return result


def _overlapping_windows(a: PixelSets, b: PixelSets) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of non-empty sets whose windows overlap (the only ones that can share a pixel)."""
    stride = a.stride
    top_a, left_a = a.windows[:, 0], a.windows[:, 1]
    bottom_a, right_a = top_a + a.windows[:, 2] * stride, left_a + a.windows[:, 3] * stride
    top_b, left_b = b.windows[:, 0], b.windows[:, 1]
    bottom_b, right_b = top_b + b.windows[:, 2] * stride, left_b + b.windows[:, 3] * stride
    overlap = (
        np.maximum(top_a[:, None], top_b[None, :]) < np.minimum(bottom_a[:, None], bottom_b[None, :])
    ) & (np.maximum(left_a[:, None], left_b[None, :]) < np.minimum(right_a[:, None], right_b[None, :]))
    overlap &= (a.areas[:, None] > 0) & (b.areas[None, :] > 0)
    ia, ib = np.nonzero(overlap)
    return ia.astype(np.int64), ib.astype(np.int64)
