"""Association cues between detections and tracks, each a vectorised similarity matrix.

2D box IoU, the motion-direction consistency cost (OC-SORT's OCM in 2D, GRASPTrack's DOCM in 3D),
appearance similarity with Deep OC-SORT's adaptive weighting, and the DANC occlusion score. The 2D
forms repeat OC-SORT's arithmetic so that the `ocsort` preset reproduces it.
"""

from __future__ import annotations

import numpy as np


def iou2d(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """IoU of x1, y1, x2, y2 boxes, (A, B); no +1 on widths (as SORT/OC-SORT)."""
    a = boxes_a[:, None, :]
    b = boxes_b[None, :, :]
    w = np.maximum(0.0, np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]))
    h = np.maximum(0.0, np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]))
    inter = w * h
    union = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1]) + (b[..., 2] - b[..., 0]) * (
        b[..., 3] - b[..., 1]
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = inter / (union - inter)
    # A degenerate placeholder box (a track never observed) has zero area: no overlap, not NaN.
    return np.nan_to_num(iou, nan=0.0, posinf=0.0, neginf=0.0)


def box_centres(boxes: np.ndarray) -> np.ndarray:
    """(N, 2) centres in (y, x) order, OC-SORT's component order for directions."""
    return np.stack([(boxes[:, 1] + boxes[:, 3]) / 2.0, (boxes[:, 0] + boxes[:, 2]) / 2.0], axis=1)


def motion_points(boxes: np.ndarray, depths: np.ndarray | None, depth_scale: float) -> np.ndarray:
    """Points whose displacements define motion directions: (y, x) or, with depths, (y, x, d * scale)."""
    centres = box_centres(boxes)
    if depths is None:
        return centres
    return np.concatenate([centres, (depths * depth_scale)[:, None]], axis=1)


def _displacement(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """end - start, with depth components that are not finite treated as no depth change."""
    delta = end - start
    if delta.shape[-1] == 3:
        delta[..., 2] = np.where(np.isfinite(delta[..., 2]), delta[..., 2], 0.0)
    return delta


def unit_direction(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Unit vector from start to end (OC-SORT's speed_direction: norm + 1e-6)."""
    delta = _displacement(start, end)
    if delta.shape[-1] == 2:
        norm = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2) + 1e-6
    else:
        norm = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2 + delta[..., 2] ** 2) + 1e-6
    return delta / norm[..., None]


def direction_cost(
    det_points: np.ndarray,
    prev_points: np.ndarray,
    prev_valid: np.ndarray,
    velocities: np.ndarray,
    det_scores: np.ndarray,
    inertia: float,
) -> np.ndarray:
    """OC-SORT's velocity-direction consistency, (N dets, T tracks), in [-0.5, 0.5] * inertia * score.

    For each track, the direction from its k-previous observation to each detection is compared with
    the track's own motion direction: cost = (pi/2 - angle) / pi, times the track's validity (it has a
    previous observation), the inertia weight and the detection score. With 3-component points this is
    DOCM; with no depth change it equals the 2D cost exactly.
    """
    n_dets, n_tracks = det_points.shape[0], prev_points.shape[0]
    if n_dets == 0 or n_tracks == 0:
        return np.zeros((n_dets, n_tracks))
    directions = unit_direction(prev_points[:, None, :], det_points[None, :, :])  # (T, N, k)
    if directions.shape[-1] == 2:
        cos = velocities[:, None, 1] * directions[..., 1] + velocities[:, None, 0] * directions[..., 0]
    else:
        cos = (
            velocities[:, None, 1] * directions[..., 1]
            + velocities[:, None, 0] * directions[..., 0]
            + velocities[:, None, 2] * directions[..., 2]
        )
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    angle_cost = (np.pi / 2.0 - np.abs(angle)) / np.pi
    valid = prev_valid.astype(np.float64)[:, None]
    return ((valid * angle_cost) * inertia).T * det_scores[:, None]


def cosine_similarity(det_embeddings: np.ndarray, track_embeddings: np.ndarray) -> np.ndarray:
    """(N, T) cosine similarity of L2-normalised embeddings."""
    return det_embeddings @ track_embeddings.T


def adaptive_appearance_weight(similarity: np.ndarray, base_weight: float, max_bonus: float) -> np.ndarray:
    """Deep OC-SORT's adaptive weight: base + half the capped top-1 minus top-2 gap of each row and column.

    A detection (row) or track (column) whose best match clearly beats its second best gets more trust
    in appearance; with a single candidate there is no gap and no bonus.
    """
    weight = np.full_like(similarity, base_weight)
    n_rows, n_cols = similarity.shape
    if n_cols >= 2:
        top = -np.sort(-similarity, axis=1)
        weight += (np.minimum(top[:, 0] - top[:, 1], max_bonus) / 2.0)[:, None]
    if n_rows >= 2:
        top = -np.sort(-similarity, axis=0)
        weight += (np.minimum(top[0] - top[1], max_bonus) / 2.0)[None, :]
    return weight


def occlusion_scores(
    overlap: np.ndarray, depths: np.ndarray, occlusion_iou: float
) -> tuple[np.ndarray, np.ndarray]:
    """DANC: occlusion of each object from an (N, N) overlap matrix and mean depths (larger = farther).

    Object i is occluded by j when overlap(i, j) > occlusion_iou and d_i > d_j (j is nearer). Its score
    is the largest such overlap (0 if none). Returns (scores (N,), occluder row (N,), -1 for none).
    """
    n = depths.shape[0]
    if n == 0:
        return np.zeros(0), np.full(0, -1, np.int64)
    with np.errstate(invalid="ignore"):
        nearer = depths[None, :] < depths[:, None]  # [i, j]: j is nearer than i
    candidate = (overlap > occlusion_iou) & nearer
    np.fill_diagonal(candidate, False)
    masked = np.where(candidate, overlap, -np.inf)
    occluder = np.argmax(masked, axis=1)
    has = candidate.any(axis=1)
    scores = np.where(has, masked[np.arange(n), occluder], 0.0)
    return scores, np.where(has, occluder, -1).astype(np.int64)
