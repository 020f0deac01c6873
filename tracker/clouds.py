"""CloudSet: many point clouds packed into one array, built from a depth map in one vectorised pass.

A frame has tens of objects; building and comparing their clouds one numpy call per object costs more
in call overhead than in arithmetic. So all clouds of a frame live in one (P, 3) float32 array with
offsets and per-cloud bounds, built by one gather + back-projection over every object's pixels, and
voxel IoU reads them without copying per pair.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tracker.depth_units import DepthUnit, valid_depth
from tracker.geometry import Camera, pixels_to_points
from tracker.masks import InstanceMask, box_window, mask_window


@dataclass(frozen=True)
class CloudSet:
    """Clouds i = points[offsets[i]:offsets[i + 1]], with lows[i] / highs[i] their bounds (inf if empty)."""

    points: np.ndarray
    offsets: np.ndarray
    lows: np.ndarray
    highs: np.ndarray

    @classmethod
    def from_arrays(cls, points: np.ndarray, offsets: np.ndarray) -> CloudSet:
        count = offsets.size - 1
        lows = np.full((count, 3), np.inf)
        highs = np.full((count, 3), -np.inf)
        columns = _columns(points)
        filled = np.flatnonzero(np.diff(offsets) > 0)
        if filled.size:
            # Segments between the starts of non-empty clouds contain exactly that cloud's points.
            starts = offsets[filled]
            lows[filled] = np.minimum.reduceat(columns, starts, axis=1).T
            highs[filled] = np.maximum.reduceat(columns, starts, axis=1).T
        clouds = cls(points, offsets, lows, highs)
        clouds.__dict__["columns"] = columns  # computed for the bounds; voxel IoU reads them too
        return clouds

    @classmethod
    def from_list(cls, clouds: Sequence[np.ndarray]) -> CloudSet:
        sizes = np.array([c.shape[0] for c in clouds], dtype=np.int64)
        points = (
            np.concatenate(list(clouds)).astype(np.float32) if len(clouds) else np.empty((0, 3), np.float32)
        )
        return cls.from_arrays(
            points.reshape(-1, 3), np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        )

    @classmethod
    def empty(cls, count: int = 0) -> CloudSet:
        return cls.from_arrays(np.empty((0, 3), np.float32), np.zeros(count + 1, np.int64))

    def __len__(self) -> int:
        return self.offsets.size - 1

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)

    @functools.cached_property
    def columns(self) -> np.ndarray:
        """The points as (3, P) float32 rows x, y, z: what per-axis arithmetic reads contiguously."""
        return _columns(self.points)

    def cloud(self, index: int) -> np.ndarray:
        return self.points[self.offsets[index] : self.offsets[index + 1]]

    def as_list(self) -> list[np.ndarray]:
        return [self.cloud(i) for i in range(len(self))]

    def subset(self, indices: np.ndarray | Sequence[int]) -> CloudSet:
        """The clouds at the given indices, in that order (points copied once; all of them in order: self)."""
        indices = np.asarray(indices, dtype=np.int64)
        if indices.size == len(self) and np.array_equal(indices, np.arange(len(self))):
            return self
        sizes = self.sizes[indices]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        gather = point_indices(self.offsets[indices], sizes)
        return CloudSet(self.points.take(gather, axis=0), offsets, self.lows[indices], self.highs[indices])

    def placed(self, rows: np.ndarray, count: int) -> CloudSet:
        """These clouds as rows `rows` (ascending) of `count` clouds, the others empty; points not copied."""
        sizes = np.zeros(count, np.int64)
        sizes[rows] = self.sizes
        lows = np.full((count, 3), np.inf)
        highs = np.full((count, 3), -np.inf)
        lows[rows], highs[rows] = self.lows, self.highs
        # rows are ascending, so spreading the sizes over all rows keeps the points in place.
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        clouds = CloudSet(self.points, offsets, lows, highs)
        if "columns" in self.__dict__:
            clouds.__dict__["columns"] = self.columns  # the same points
        return clouds


def _columns(points: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(points.reshape(-1, 3).T, dtype=np.float32)


def point_indices(starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Concatenated ranges starts[i] .. starts[i] + sizes[i] as one index array."""
    total = int(sizes.sum())
    if total == 0:
        return np.empty(0, np.int64)
    ends = np.cumsum(sizes)
    shift = np.repeat(starts - (ends - sizes), sizes)
    return np.arange(total, dtype=np.int64) + shift


def object_pixel_sets(
    boxes: np.ndarray,
    masks: Sequence[InstanceMask | None],
    image_shape: tuple[int, int],
    stride: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every object's pixels (its mask, or its box when the mask is None) on the frame lattice (rows and
    columns divisible by stride) as rows, columns and the owner of each pixel, each object's in raster
    order. One lattice for all objects, so a pixel two masks share is in both objects' sets.

    All objects' lattice windows are laid end to end and searched in one pass (a call per object costs
    more than its pixels at tens of objects a frame).
    """
    windows, row0, col0, widths = [], [], [], []
    for box, mask in zip(boxes, masks, strict=True):
        if mask is None:
            top, left, rows, cols = box_window(box, image_shape, stride)
            window = np.ones(rows * cols, bool)
        else:
            top, left, bitmap = mask_window(mask, image_shape, stride)
            cols, window = bitmap.shape[1], bitmap.ravel()
        windows.append(window)
        row0.append(top)
        col0.append(left)
        widths.append(max(cols, 1))
    if not windows:
        empty = np.empty(0, np.int64)
        return empty, empty, empty
    sizes = np.array([w.size for w in windows], dtype=np.int64)
    ends = np.cumsum(sizes)
    hits = np.flatnonzero(np.concatenate(windows))
    counts = np.diff(np.searchsorted(hits, ends), prepend=0)
    owner = np.repeat(np.arange(len(windows)), counts)
    local = hits - np.repeat(ends - sizes, counts)
    width = np.repeat(np.array(widths, dtype=np.int64), counts)
    # Row within the window by a float64 division (exact here: (c + 0.5) / width stays inside (0, 1)),
    # several times faster than numpy's integer divmod by a per-element divisor.
    local_rows = ((local + 0.5) / width).astype(np.int64)
    local_cols = local - local_rows * width
    rows = local_rows * stride + np.repeat(np.array(row0, dtype=np.int64), counts)
    cols = local_cols * stride + np.repeat(np.array(col0, dtype=np.int64), counts)
    return rows, cols, owner


class Measured(NamedTuple):
    """What measure_objects found: mean depths (N,), the clouds (or None), and each object's pixels on
    the lattice (N,) before invalid depth was dropped (so sizes / pixels is the depth validity)."""

    depths: np.ndarray
    clouds: CloudSet | None
    pixels: np.ndarray


def measure_objects(
    depth: np.ndarray,
    depth_unit: DepthUnit,
    camera: Camera | None,
    boxes: np.ndarray,
    masks: Sequence[InstanceMask | None],
    *,
    build_clouds: bool,
    box_centre_principal_point: bool = False,
    stride: int = 1,
) -> Measured:
    """Mean depth (N,) of each object and, if asked, all their camera-frame clouds as one CloudSet.

    An object's pixels are its mask (or its box when the mask is None) on the frame lattice of the given
    stride (1: every pixel, the paper); pixels whose depth is not valid in depth_unit are skipped. The
    mean depth and the cloud use the same pixels, so the same inputs always give the same values, and a
    pixel shared by two objects becomes the same point in both clouds. Pixels are back-projected at
    their centres (u + 0.5, v + 0.5).
    """
    if build_clouds and camera is None:
        raise ValueError("point clouds need a camera (intrinsics); none was given")
    count = len(boxes)
    image_shape = (int(depth.shape[0]), int(depth.shape[1]))
    rows, cols, owner = object_pixel_sets(boxes, masks, image_shape, stride)
    pixels = np.bincount(owner, minlength=count)
    z = depth.ravel().take(rows * image_shape[1] + cols)
    valid = valid_depth(z, depth_unit)
    if not valid.all():
        rows, cols, owner, z = rows[valid], cols[valid], owner[valid], z[valid]
    valid_counts = np.bincount(owner, minlength=count)
    sums = np.bincount(owner, weights=z, minlength=count)
    with np.errstate(invalid="ignore", divide="ignore"):
        depths = np.where(valid_counts > 0, sums / valid_counts, math.nan)
    if not build_clouds:
        return Measured(depths, None, pixels)
    assert camera is not None
    if box_centre_principal_point:
        cx = ((boxes[:, 0] + boxes[:, 2]) / 2.0)[owner]
        cy = ((boxes[:, 1] + boxes[:, 3]) / 2.0)[owner]
    else:
        cx, cy = camera.cx, camera.cy
    points = pixels_to_points(rows, cols, z, camera, cx, cy)
    offsets = np.concatenate([[0], np.cumsum(valid_counts)]).astype(np.int64)
    return Measured(depths, CloudSet.from_arrays(points, offsets), pixels)
