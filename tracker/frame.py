"""What goes into one tracker step and what comes out: FrameInputs and FrameResult.

These are the tracker's input/output contract. Validation happens here, once, so the stages can trust
shapes and finiteness; errors say what is wrong in one line (callers prefix file and frame).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tracker.depth_units import DEPTH_UNITS, DepthUnit
from tracker.masks import InstanceMask

if TYPE_CHECKING:
    from tracker.geometry import Camera
    from tracker.trace import FrameTrace

BoxSegmenter = Callable[[np.ndarray], Sequence[InstanceMask]]
"""Box-prompted segmenter for the current frame: boxes (K, 4) x1, y1, x2, y2 -> one mask per box."""


@dataclass(frozen=True)
class FrameInputs:
    """Everything the tracker needs for one frame.

    detections: (N, 5) x1, y1, x2, y2, score in pixels, in any order; every output keeps the row index.
    depth: (H, W) float32 in depth_unit; pixels that are not valid depth in that unit (tracker.depth_units)
        are skipped.
    masks: one InstanceMask per detection row (mask-guided projection), or None.
    embeddings: (N, D) appearance embeddings (L2-normalised here), or None to switch appearance off.
    camera: intrinsics for back-projection (needed whenever clouds are built).
    segment_boxes: box-prompted segmenter on this frame, used for the tracks' predicted boxes.
    """

    detections: np.ndarray
    depth: np.ndarray | None = None
    depth_unit: DepthUnit = "m"
    masks: Sequence[InstanceMask] | None = None
    embeddings: np.ndarray | None = None
    camera: Camera | None = None
    segment_boxes: BoxSegmenter | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        dets = np.asarray(self.detections, dtype=np.float64)
        if dets.size == 0:
            dets = np.empty((0, 5))
        if dets.ndim != 2 or dets.shape[1] != 5:
            raise ValueError(f"detections must have shape (N, 5) [x1, y1, x2, y2, score], got {dets.shape}")
        if not np.isfinite(dets).all():
            row = int(np.flatnonzero(~np.isfinite(dets).all(axis=1))[0])
            raise ValueError(f"detection row {row} is not finite: {dets[row].tolist()}")
        if (dets[:, 2] <= dets[:, 0]).any() or (dets[:, 3] <= dets[:, 1]).any():
            row = int(np.flatnonzero((dets[:, 2] <= dets[:, 0]) | (dets[:, 3] <= dets[:, 1]))[0])
            raise ValueError(f"detection row {row} has non-positive width or height: {dets[row].tolist()}")
        object.__setattr__(self, "detections", dets)
        count = dets.shape[0]
        if self.depth_unit not in DEPTH_UNITS:
            raise ValueError(f"depth_unit must be one of {', '.join(DEPTH_UNITS)}, got {self.depth_unit!r}")
        if self.depth is not None:
            depth = np.asarray(self.depth)
            if depth.ndim != 2:
                raise ValueError(f"depth must be a 2-D (H, W) map, got shape {depth.shape}")
            if depth.dtype != np.float32:
                depth = depth.astype(np.float32)
            object.__setattr__(self, "depth", depth)
        if self.masks is not None:
            if len(self.masks) != count:
                raise ValueError(f"got {len(self.masks)} masks for {count} detections")
            if not all(isinstance(m, InstanceMask) for m in self.masks):
                raise ValueError("masks must be InstanceMask objects (use InstanceMask.from_full)")
        if self.embeddings is not None:
            emb = np.asarray(self.embeddings, dtype=np.float64)
            if emb.ndim != 2 or emb.shape[0] != count:
                raise ValueError(f"embeddings must have shape ({count}, D), got {emb.shape}")
            if not np.isfinite(emb).all():
                raise ValueError("embeddings contain NaN or infinite values")
            norms = np.linalg.norm(emb, axis=1, keepdims=True)
            object.__setattr__(self, "embeddings", emb / np.maximum(norms, 1e-12))

    @property
    def image_shape(self) -> tuple[int, int] | None:
        return None if self.depth is None else (int(self.depth.shape[0]), int(self.depth.shape[1]))


DEGENERATE_SHARE = 0.8
"""Voxel IoU is degenerate when at least this share of overlapping pairs is exactly 0 or exactly 1..."""
DEGENERATE_VOXELS = 4
"""...or when the median object occupies at most this many voxels: it cannot grade overlap then."""
MIN_PAIRS_TO_JUDGE = 20


@dataclass(frozen=True)
class CloudStats:
    """How good the clouds were that the association used, on one frame or summed over a run: the
    depth-quality diagnostic of voxel runs.

    Pairs are stage-1 (detection, track) pairs whose boxes overlap (2D IoU > 0) and whose clouds are
    both non-empty: there voxel IoU should grade the overlap, and exactly 0 or exactly 1 says it cannot
    (depth puts them apart, or the voxels are too coarse to tell them apart).
    """

    detections: int
    empty_detections: int
    tracks: int
    """Track clouds of stages 1-2 (built only on frames with detections)."""
    empty_tracks: int
    pixels: int = 0
    """Lattice pixels under the detections' masks (or boxes)."""
    valid_pixels: int = 0
    """Of them, those with valid depth."""
    pairs: int = 0
    pairs_zero: int = 0
    pairs_one: int = 0
    occupied_voxels: tuple[int, ...] = ()
    """Voxels each detection's non-empty cloud occupies (on the global grid of the run's voxel size)."""

    def __add__(self, other: CloudStats) -> CloudStats:
        return CloudStats(*(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)))

    @property
    def depth_validity(self) -> float:
        return self.valid_pixels / self.pixels if self.pixels else math.nan

    @property
    def median_occupied_voxels(self) -> float:
        return float(np.median(self.occupied_voxels)) if self.occupied_voxels else math.nan

    @property
    def degenerate_share(self) -> float:
        """Share of overlapping pairs whose voxel IoU is exactly 0 or exactly 1."""
        return (self.pairs_zero + self.pairs_one) / self.pairs if self.pairs else math.nan

    def degenerate(self) -> bool:
        """Whether voxel IoU cannot grade overlap with this depth and voxel size (enough pairs seen)."""
        if self.pairs < MIN_PAIRS_TO_JUDGE:
            return False
        return self.degenerate_share >= DEGENERATE_SHARE or self.median_occupied_voxels <= DEGENERATE_VOXELS

    def summary(self) -> dict[str, float]:
        """The counts and the derived figures as plain numbers (for JSON, properties and tables)."""
        counts = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "occupied_voxels"
        }
        return {
            **counts,
            "depth_validity": self.depth_validity,
            "median_occupied_voxels": self.median_occupied_voxels,
            "degenerate_share": self.degenerate_share,
        }

    def describe(self) -> str:
        """One line: 'empty clouds 3 of 120 detections, 0 of 97 tracks; depth valid 98.1 %; ...'."""
        parts = [
            f"empty clouds {self.empty_detections} of {self.detections} detections, "
            f"{self.empty_tracks} of {self.tracks} tracks",
            f"depth valid {100 * self.depth_validity:.1f} %" if self.pixels else "no depth pixels",
            f"median {self.median_occupied_voxels:g} voxels per object" if self.occupied_voxels else "",
            (
                f"overlapping pairs {self.pairs}: {100 * self.pairs_zero / self.pairs:.0f} % at voxel IoU 0, "
                f"{100 * self.pairs_one / self.pairs:.0f} % at 1"
            )
            if self.pairs
            else "no overlapping pairs",
        ]
        return "; ".join(p for p in parts if p)


@dataclass(frozen=True)
class FrameResult:
    """The tracks reported for one frame.

    tracks: (M, 7) x1, y1, x2, y2, track_id, score, det_index. det_index is the input detection row that
    produced the reported box (-1 if none). Rows come in the reference OC-SORT output order.
    """

    frame_index: int
    tracks: np.ndarray
    trace: FrameTrace | None = None
    """Every intermediate of this step, when the tracker was created with trace=True."""
    clouds: CloudStats | None = None
    """Empty-cloud counts when the decisions used clouds (voxel association), traced or not."""

    @property
    def track_ids(self) -> np.ndarray:
        return self.tracks[:, 4].astype(np.int64)

    @property
    def boxes(self) -> np.ndarray:
        return self.tracks[:, :4]
