"""The box itself as the mask: the paper's mask-free ablation (`--masks box`).

A box covers the pixels whose centres lie inside it (`tracker.masks.box_pixel_bounds`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask


def as_boxes(boxes: np.ndarray) -> np.ndarray:
    """(K, 4) float64 x1, y1, x2, y2 from box prompts or detections (K, >= 4); an empty input gives (0, 4)."""
    array = np.asarray(boxes, dtype=np.float64)
    return np.empty((0, 4)) if array.size == 0 else array.reshape(-1, array.shape[-1])[:, :4]


class BoxMaskSegmenter:
    """Segmenter that returns each box prompt as a filled rectangle mask (no segmentation at all)."""

    def describe(self) -> dict[str, Any]:
        return {"kind": "box", "what": "the box itself as the mask (paper ablation: no segmentation)"}

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        shape = frame.image_shape
        return [InstanceMask.from_box(box, shape) for box in as_boxes(boxes)]
