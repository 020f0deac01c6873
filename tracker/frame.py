"""What goes into one tracker step and what comes out: FrameInputs, InstanceMask, FrameResult.

These are the tracker's input/output contract. Validation happens here, once, so the stages can trust
shapes and finiteness; errors say what is wrong in one line (callers prefix file and frame).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from tracker.geometry import Camera
    from tracker.trace import FrameTrace

DepthUnit = Literal["m", "relative255"]
"""Unit of a depth map: metres (metric depth), or relative depth rescaled to [0, 255] as the paper does."""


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
    def from_full(cls, mask: np.ndarray) -> InstanceMask:
        """Crop a full-frame boolean mask to the bounding box of its pixels (an empty mask stays 0x0)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.ndim != 2:
            raise ValueError(f"full-frame mask must be 2-D, got shape {mask.shape}")
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        if rows.size == 0:
            return cls(0, 0, np.zeros((0, 0), bool))
        return cls(int(cols[0]), int(rows[0]), mask[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].copy())

    @classmethod
    def from_box(cls, box: np.ndarray, image_shape: tuple[int, int]) -> InstanceMask:
        """The box itself as a mask (pixels whose centres lie inside it), clipped to the image."""
        from tracker.geometry import box_pixels

        rows, cols = box_pixels(np.asarray(box, dtype=np.float64), image_shape)
        if rows.size == 0:
            return cls(0, 0, np.zeros((0, 0), bool))
        y0, x0 = int(rows[0]), int(cols[0])
        return cls(x0, y0, np.ones((int(rows[-1]) - y0 + 1, int(cols[-1]) - x0 + 1), bool))

    @property
    def area(self) -> int:
        return int(np.count_nonzero(self.bitmap))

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


BoxSegmenter = Callable[[np.ndarray], Sequence[InstanceMask]]
"""Box-prompted segmenter for the current frame: boxes (K, 4) x1, y1, x2, y2 -> one mask per box."""


@dataclass(frozen=True)
class FrameInputs:
    """Everything the tracker needs for one frame.

    detections: (N, 5) x1, y1, x2, y2, score in pixels, in any order; every output keeps the row index.
    depth: (H, W) float32 in depth_unit; non-finite or non-positive pixels are invalid and skipped.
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

    @property
    def track_ids(self) -> np.ndarray:
        return self.tracks[:, 4].astype(np.int64)

    @property
    def boxes(self) -> np.ndarray:
        return self.tracks[:, :4]

    @property
    def det_indices(self) -> np.ndarray:
        return self.tracks[:, 6].astype(np.int64)
