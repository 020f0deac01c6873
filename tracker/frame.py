"""What goes into one tracker step and what comes out: FrameInputs and FrameResult.

These are the tracker's input/output contract. Validation happens here, once, so the stages can trust
shapes and finiteness; errors say what is wrong in one line (callers prefix file and frame).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tracker.depth_units import DEPTH_UNITS, DepthUnit
from tracker.masks import InstanceMask

if TYPE_CHECKING:
    from tracker.cloud_stats import CloudStats
    from tracker.geometry import Camera
    from tracker.stage_counts import StageCounts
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
    image_size: (H, W) of the frame, which bounds the objects' pixel sets (mask IoU); default: the depth
        map's shape.
    """

    detections: np.ndarray
    depth: np.ndarray | None = None
    depth_unit: DepthUnit = "m"
    masks: Sequence[InstanceMask] | None = None
    embeddings: np.ndarray | None = None
    camera: Camera | None = None
    segment_boxes: BoxSegmenter | None = field(default=None, compare=False)
    image_size: tuple[int, int] | None = None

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
        if self.image_size is not None and self.depth is not None and self.image_shape != self.depth.shape:
            raise ValueError(f"depth map of shape {self.depth.shape} for a frame of size {self.image_size}")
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
        """(H, W) of the frame, None when neither the depth map nor image_size gives it."""
        if self.image_size is not None:
            return (int(self.image_size[0]), int(self.image_size[1]))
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
    clouds: CloudStats | None = None
    """Empty-cloud counts when the decisions used clouds (voxel association), traced or not."""
    stages: Mapping[str, StageCounts] = field(default_factory=dict)
    """Each stage that ran: the pairs it compared, let through and matched, traced or not."""
    voxel_size: float | None = None
    """The voxel edge this frame used, in its depth unit (None when the decisions used no clouds)."""

    @property
    def track_ids(self) -> np.ndarray:
        return self.tracks[:, 4].astype(np.int64)

    @property
    def boxes(self) -> np.ndarray:
        return self.tracks[:, :4]
