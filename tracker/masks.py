"""Instance masks and which image pixels an object covers: the pixels of a mask or a box, on the frame's
pixel lattice.

A box covers the pixels whose centres lie inside it (pixel (r, c) has its centre at (c + 0.5, r + 0.5)).
Clouds sample objects on one lattice per frame, every `stride`-th row and column counted from pixel
(0, 0), never per object: the same pixel is then the same 3D point in every cloud built from that frame
(a detection's and a track's), so overlapping masks share their points and voxels at any voxel size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def box_pixel_bounds(
    box: np.ndarray, image_shape: tuple[int, int] | None = None
) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1), half-open, of the pixels whose centres lie inside an x1, y1, x2, y2 box;
    clipped to the image when its shape is given. An empty range has row1 == row0 or col1 == col0."""
    col0 = math.ceil(float(box[0]) - 0.5)
    row0 = math.ceil(float(box[1]) - 0.5)
    col1 = math.floor(float(box[2]) - 0.5) + 1
    row1 = math.floor(float(box[3]) - 0.5) + 1
    if image_shape is not None:
        height, width = image_shape
        row0, col0 = max(0, row0), max(0, col0)
        row1, col1 = min(height, row1), min(width, col1)
    return row0, max(row0, row1), col0, max(col0, col1)


@dataclass(frozen=True)
class InstanceMask:
    """A binary instance mask stored as a crop: bitmap[r, c] covers image pixel (y0 + r, x0 + c)."""

    x0: int
    y0: int
    bitmap: np.ndarray

    def __post_init__(self) -> None:
        if self.bitmap.ndim != 2:
            raise ValueError(f"mask bitmap must be 2-D, got shape {self.bitmap.shape}")
        if self.bitmap.dtype != np.bool_:
            object.__setattr__(self, "bitmap", self.bitmap.astype(bool))

    @classmethod
    def empty(cls) -> InstanceMask:
        """A mask of no pixels (a 0x0 crop)."""
        return cls(0, 0, np.zeros((0, 0), bool))

    @classmethod
    def from_full(cls, mask: np.ndarray) -> InstanceMask:
        """Crop a full-frame boolean mask to the bounding box of its pixels (an empty mask stays 0x0)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.ndim != 2:
            raise ValueError(f"full-frame mask must be 2-D, got shape {mask.shape}")
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        if rows.size == 0:
            return cls.empty()
        return cls(int(cols[0]), int(rows[0]), mask[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].copy())

    @classmethod
    def from_box(cls, box: np.ndarray, image_shape: tuple[int, int]) -> InstanceMask:
        """The box itself as a mask (the pixels whose centres lie inside it), clipped to the image."""
        row0, row1, col0, col1 = box_pixel_bounds(box, image_shape)
        if row1 == row0 or col1 == col0:
            return cls.empty()
        return cls(col0, row0, np.ones((row1 - row0, col1 - col0), bool))

    @property
    def area(self) -> int:
        return int(np.count_nonzero(self.bitmap))

    def shared_pixels(self, other: InstanceMask) -> int:
        """How many pixels this mask and `other` both cover."""
        h, w = self.bitmap.shape
        oh, ow = other.bitmap.shape
        # The overlap of the two crops, in image pixels.
        r0, c0 = max(self.y0, other.y0), max(self.x0, other.x0)
        r1, c1 = min(self.y0 + h, other.y0 + oh), min(self.x0 + w, other.x0 + ow)
        if r1 <= r0 or c1 <= c0:
            return 0
        mine = self.bitmap[r0 - self.y0 : r1 - self.y0, c0 - self.x0 : c1 - self.x0]
        theirs = other.bitmap[r0 - other.y0 : r1 - other.y0, c0 - other.x0 : c1 - other.x0]
        return int(np.count_nonzero(mine & theirs))

    def to_full(self, image_shape: tuple[int, int]) -> np.ndarray:
        """Paste the crop into a full-frame boolean mask (parts outside the image are dropped)."""
        height, width = image_shape
        full = np.zeros((height, width), bool)
        h, w = self.bitmap.shape
        r0, c0 = max(self.y0, 0), max(self.x0, 0)
        r1, c1 = min(self.y0 + h, height), min(self.x0 + w, width)
        if r1 > r0 and c1 > c0:
            full[r0:r1, c0:c1] = self.bitmap[r0 - self.y0 : r1 - self.y0, c0 - self.x0 : c1 - self.x0]
        return full


def _first_on_lattice(start: int, stride: int) -> int:
    """The smallest multiple of stride that is >= start."""
    return -(-start // stride) * stride


def mask_window(
    mask: InstanceMask, image_shape: tuple[int, int], stride: int = 1
) -> tuple[int, int, np.ndarray]:
    """(row0, col0, window): the part of the mask inside the image on the frame lattice (rows and columns
    divisible by stride), window[r, c] being pixel (row0 + r * stride, col0 + c * stride); a view."""
    height, width = image_shape
    h, w = mask.bitmap.shape
    # Clip the crop to the image first, then start it on the lattice.
    row0 = _first_on_lattice(max(mask.y0, 0), stride)
    col0 = _first_on_lattice(max(mask.x0, 0), stride)
    row1, col1 = min(mask.y0 + h, height), min(mask.x0 + w, width)
    if row1 <= row0 or col1 <= col0:
        return row0, col0, np.zeros((0, 0), bool)
    window = mask.bitmap[row0 - mask.y0 : row1 - mask.y0 : stride, col0 - mask.x0 : col1 - mask.x0 : stride]
    return row0, col0, window


def box_window(box: np.ndarray, image_shape: tuple[int, int], stride: int = 1) -> tuple[int, int, int, int]:
    """(row0, col0, rows, cols): the lattice pixels whose centres lie inside an x1, y1, x2, y2 box, clipped
    to the image, are rows x cols pixels from (row0, col0) on, stride apart."""
    row0, row1, col0, col1 = box_pixel_bounds(box, image_shape)
    row0, col0 = _first_on_lattice(row0, stride), _first_on_lattice(col0, stride)
    return row0, col0, max(0, -(-(row1 - row0) // stride)), max(0, -(-(col1 - col0) // stride))


def lattice_windows(
    boxes: np.ndarray,
    masks: Sequence[InstanceMask | None],
    image_shape: tuple[int, int],
    stride: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Every object's pixels (its mask, or its box when the mask is None) on the frame lattice (rows and
    columns divisible by stride): (N, 5) int64 windows (row0, col0, rows, cols, first bit, -1 for a
    whole box) and the masks' window bits laid end to end, each in raster order. One lattice for all
    objects, so a pixel two masks share is in both objects' sets."""
    windows = np.empty((len(boxes), 5), np.int64)
    bits, first = [], 0
    for k, (box, mask) in enumerate(zip(boxes, masks, strict=True)):
        if mask is None:
            windows[k] = (*box_window(box, image_shape, stride), -1)
            continue
        top, left, bitmap = mask_window(mask, image_shape, stride)
        windows[k] = (top, left, bitmap.shape[0], bitmap.shape[1], first)
        bits.append(bitmap.ravel())
        first += bitmap.size
    return (np.concatenate(bits) if bits else np.zeros(0, bool)), windows
