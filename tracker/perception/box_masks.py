"""The box itself as the mask: the paper's mask-free ablation (`--masks box`).

A box covers the pixels whose centres lie inside it (the convention of `tracker.geometry.box_pixels`);
`box_bounds` gives that pixel rectangle without building index arrays, for providers that crop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tracker.frame import InstanceMask
from tracker.io.sequence import FrameContext


def as_boxes(boxes: np.ndarray) -> np.ndarray:
    """(K, 4) float64 x1, y1, x2, y2 from box prompts or detections (K, >= 4); an empty input gives (0, 4)."""
    array = np.asarray(boxes, dtype=np.float64)
    return np.empty((0, 4)) if array.size == 0 else array.reshape(-1, array.shape[-1])[:, :4]


def box_bounds(box: np.ndarray, image_shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1), half-open, of the pixels whose centres fall inside an x1, y1, x2, y2 box,
    clipped to the image; empty (row1 <= row0 or col1 <= col0) when the box covers no pixel centre."""
    height, width = image_shape
    col0 = max(0, math.ceil(float(box[0]) - 0.5))
    row0 = max(0, math.ceil(float(box[1]) - 0.5))
    col1 = min(width, math.floor(float(box[2]) - 0.5) + 1)
    row1 = min(height, math.floor(float(box[3]) - 0.5) + 1)
    return row0, row1, col0, col1


class BoxMaskSegmenter:
    """Segmenter that returns each box prompt as a filled rectangle mask (no segmentation at all)."""

    def describe(self) -> dict[str, Any]:
        return {"kind": "box", "what": "the box itself as the mask (paper ablation: no segmentation)"}

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        shape = frame.image_shape
        return [InstanceMask.from_box(box, shape) for box in as_boxes(boxes)]
