"""Box IoU as TrackEval computes it for MOTChallenge x, y, w, h boxes.

The exact arithmetic matters: matches are decided at thresholds (IoU >= 0.5) and Hungarian ties, so a
box's far corner is x + w and its area comes from the corners, as in TrackEval, not from w * h.
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)
"""TrackEval's tolerance in its threshold tests (`>= t - eps`, `> 0 + eps`)."""


def box_iou(gt_boxes: np.ndarray, tracker_boxes: np.ndarray) -> np.ndarray:
    """(G, T) IoU of (G, 4) and (T, 4) x, y, w, h boxes; 0 where either area or the union is <= EPS."""
    first = _corners(gt_boxes)[:, np.newaxis, :]
    second = _corners(tracker_boxes)[np.newaxis, :, :]
    lower = np.minimum(first, second)
    upper = np.maximum(first, second)
    intersection = np.maximum(lower[..., 2] - upper[..., 0], 0) * np.maximum(lower[..., 3] - upper[..., 1], 0)
    first_area = (first[..., 2] - first[..., 0]) * (first[..., 3] - first[..., 1])
    second_area = (second[..., 2] - second[..., 0]) * (second[..., 3] - second[..., 1])
    union = first_area + second_area - intersection
    # Degenerate boxes (zero or negative area) overlap nothing.
    degenerate = (first_area <= EPS) | (second_area <= EPS) | (union <= EPS)
    return np.where(degenerate, 0.0, intersection / np.where(union <= EPS, 1.0, union))


def _corners(boxes: np.ndarray) -> np.ndarray:
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return np.concatenate([boxes[:, :2], boxes[:, :2] + boxes[:, 2:]], axis=1)
