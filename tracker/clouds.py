"""CloudSet: many point clouds packed into one array, built from a depth map in one compiled pass.

A frame has tens of objects; building and comparing their clouds one numpy call per object costs more
in call overhead than in arithmetic. So all clouds of a frame live in one (3, P) float32 array of x, y
and z rows (what per-axis arithmetic reads contiguously) with offsets and per-cloud bounds, built by one
walk over every object's pixels (`tracker.cloud_kernels`), and voxel IoU reads them without copying
per pair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tracker.depth_units import DepthUnit
from tracker.geometry import Camera
from tracker.masks import InstanceMask, lattice_windows

EMPTY_CLOUD = np.empty((0, 3), np.float32)
"""The (0, 3) cloud of an object without points, shared (never written to)."""


@dataclass(frozen=True)
class CloudSet:
    """Clouds i = columns[:, offsets[i]:offsets[i + 1]] (x, y, z rows), with lows[i] / highs[i] their
    bounds (inf if empty)."""

    columns: np.ndarray
    offsets: np.ndarray
    lows: np.ndarray
    highs: np.ndarray

    @classmethod
    def from_columns(cls, columns: np.ndarray, offsets: np.ndarray) -> CloudSet:
        """The clouds of (3, P) float32 coordinate rows split at offsets, with their bounds."""
        count = offsets.size - 1
        lows = np.full((count, 3), np.inf)
        highs = np.full((count, 3), -np.inf)
        filled = np.flatnonzero(np.diff(offsets) > 0)
        if filled.size:
            # Segments between the starts of non-empty clouds contain exactly that cloud's points.
            starts = offsets[filled]
            lows[filled] = np.minimum.reduceat(columns, starts, axis=1).T
            highs[filled] = np.maximum.reduceat(columns, starts, axis=1).T
        return cls(columns, offsets, lows, highs)

    @classmethod
    def from_list(cls, clouds: Sequence[np.ndarray]) -> CloudSet:
        """Clouds given as (n, 3) arrays."""
        sizes = np.array([c.shape[0] for c in clouds], dtype=np.int64)
        points = np.concatenate([np.reshape(c, (-1, 3)) for c in clouds]) if len(clouds) else np.empty((0, 3))
        return cls.from_columns(
            np.ascontiguousarray(points.T, np.float32),
            np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        )

    @classmethod
    def empty(cls, count: int = 0) -> CloudSet:
        return cls.from_columns(np.empty((3, 0), np.float32), np.zeros(count + 1, np.int64))

    def __len__(self) -> int:
        return self.offsets.size - 1

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def points(self) -> np.ndarray:
        """All points as (P, 3): a view of the columns."""
        return self.columns.T

    def cloud(self, index: int) -> np.ndarray:
        """Cloud `index` as (n, 3) points: a view (copy it to keep it past the frame)."""
        return self.columns[:, self.offsets[index] : self.offsets[index + 1]].T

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
        return CloudSet(self.columns.take(gather, axis=1), offsets, self.lows[indices], self.highs[indices])

    def placed(self, rows: np.ndarray, count: int) -> CloudSet:
        """These clouds as rows `rows` (ascending) of `count` clouds, the others empty; points not copied."""
        sizes = np.zeros(count, np.int64)
        sizes[rows] = self.sizes
        lows = np.full((count, 3), np.inf)
        highs = np.full((count, 3), -np.inf)
        lows[rows], highs[rows] = self.lows, self.highs
        # rows are ascending, so spreading the sizes over all rows keeps the points in place.
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return CloudSet(self.columns, offsets, lows, highs)


def point_indices(starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Concatenated ranges starts[i] .. starts[i] + sizes[i] as one index array."""
    total = int(sizes.sum())
    if total == 0:
        return np.empty(0, np.int64)
    ends = np.cumsum(sizes)
    shift = np.repeat(starts - (ends - sizes), sizes)
    return np.arange(total, dtype=np.int64) + shift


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
    from tracker import cloud_kernels  # numba loads in about 0.5 s: only when depth is used

    if build_clouds and camera is None:
        raise ValueError("point clouds need a camera (intrinsics); none was given")
    image_shape = (int(depth.shape[0]), int(depth.shape[1]))
    bits, windows = lattice_windows(boxes, masks, image_shape, stride)
    centres = np.zeros((len(boxes), 2))
    if camera is not None:
        if box_centre_principal_point:
            centres[:] = (boxes[:, 0:2] + boxes[:, 2:4]) / 2.0
        else:
            centres[:] = (camera.cx, camera.cy)
    pixels, offsets, sums, columns = cloud_kernels.measure_windows(
        np.ascontiguousarray(depth, np.float32),
        depth_unit == "relative255",
        bits,
        windows,
        stride,
        _pixel_bound(bits, windows) if build_clouds else 0,
        (float(camera.fx), float(camera.fy)) if camera is not None else (1.0, 1.0),
        centres,
        build_clouds,
    )
    valid = np.diff(offsets)
    with np.errstate(invalid="ignore", divide="ignore"):
        depths = np.where(valid > 0, sums / valid, math.nan)
    if not build_clouds:
        return Measured(depths, None, pixels)
    return Measured(depths, CloudSet.from_columns(columns, offsets), pixels)


def _pixel_bound(bits: np.ndarray, windows: np.ndarray) -> int:
    """How many pixels the windows can hold: the masks' set bits and the whole boxes' cells."""
    return int(np.count_nonzero(bits)) + int(windows[windows[:, 4] < 0, 2:4].prod(axis=1).sum())
