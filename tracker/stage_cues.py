"""The cue matrices of an association stage, each an (R detections, C tracks) matrix under its name
(tracker.trace.CUE_NAMES): the geometric cues every stage compares, and stage 1's direction consistency
and appearance on top of them.

A stage is its cue matrices, then OC-SORT's gate and assignment on one of them, then the matches
applied; which geometric cue gates and assigns is chosen by name (GEOMETRIC_CUE), so a stage can be
read, and compared between runs, cue by cue.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tracker.clouds import CloudSet
from tracker.config import Association, TrackerConfig
from tracker.cues import adaptive_appearance_weight, cosine_similarity, direction_cost, iou2d, motion_points
from tracker.measurement import MeasuredDetections
from tracker.track import Track
from tracker.voxels import voxel_iou_matrix

GEOMETRIC_CUE: dict[Association, str] = {"iou2d": "iou2d", "voxel": "voxel_iou"}
"""The cue that gates and assigns every stage, by TrackerConfig.association."""


def geometric_cues(
    config: TrackerConfig,
    voxel_size: float,
    dets: MeasuredDetections,
    rows: np.ndarray,
    track_boxes: np.ndarray,
    track_clouds: CloudSet | None,
) -> dict[str, np.ndarray]:
    """The stage's geometric cue (2D IoU, or voxel IoU of the clouds) and, when tracing, the other one,
    between the detections of input `rows` and tracks given by their (C, 4) boxes and their clouds (one
    per box, or None).

    The other cue is computed only for the trace (so that a 2D-IoU run can be compared with a voxel run
    pair by pair) and only where its inputs exist; it never enters the decision.
    """
    voxel = config.association == "voxel"
    # 2D IoU always: the geometric cue of 2D runs, the empty-cloud fallback and the depth-quality
    # diagnostic of voxel runs, and the other run's cue in a trace.
    cues: dict[str, np.ndarray] = {"iou2d": iou2d(dets.boxes[rows, :4], track_boxes)}
    if rows.size == 0 or track_boxes.shape[0] == 0:
        # Nothing to compare (e.g. a frame without detections): no clouds were built, none needed.
        if voxel or (dets.clouds is not None and track_clouds is not None):
            cues["voxel_iou"] = np.zeros((rows.size, track_boxes.shape[0]))
    elif dets.clouds is not None and track_clouds is not None:
        det_clouds = dets.clouds.subset(rows)
        overlap = voxel_iou_matrix(det_clouds, track_clouds, voxel_size, config.voxel_grid)
        if voxel and config.empty_cloud == "iou2d":
            # Without a cloud on either side the box is the only geometry known: take its 2D IoU.
            empty = (det_clouds.sizes == 0)[:, None] | (track_clouds.sizes == 0)[None, :]
            overlap = np.where(empty, cues["iou2d"], overlap)
        cues["voxel_iou"] = overlap
    elif voxel:
        raise ValueError("voxel association needs point clouds for detections and tracks")
    return cues


def first_stage_cues(
    config: TrackerConfig,
    voxel_size: float,
    dets: MeasuredDetections,
    rows: np.ndarray,
    tracks: Sequence[Track],
    predicted: np.ndarray,
    track_clouds: CloudSet | None,
) -> dict[str, np.ndarray]:
    """Stage 1's cues between the detections of input `rows` and every track at its predicted box: the
    geometric ones, the direction consistency (OC-SORT's OCM, or DOCM in 3D), with appearance the cosine
    similarity and its adaptive weight, and `total`, the similarity the solver maximises (the geometric
    cue + direction + weighted appearance)."""
    det_boxes = dets.boxes[rows]
    cues = geometric_cues(config, voxel_size, dets, rows, predicted, track_clouds)
    geometric = cues[GEOMETRIC_CUE[config.association]]
    depth_scale = config.docm_depth_scale if config.docm else None
    previous = [t.previous_observation() for t in tracks]
    prev_boxes = np.array([p[0] for p in previous]).reshape(-1, 5)
    prev_depths = np.array([p[1] for p in previous]) if config.docm else None
    det_depths = dets.depths[rows] if config.docm else None
    scale = 1.0 if depth_scale is None else depth_scale
    dims = 3 if config.docm else 2
    velocities = np.array([t.velocity if t.velocity is not None else np.zeros(dims) for t in tracks]).reshape(
        -1, dims
    )
    direction = direction_cost(
        motion_points(det_boxes[:, :4], det_depths, scale),
        motion_points(prev_boxes[:, :4], prev_depths, scale),
        prev_boxes[:, 4] >= 0,
        velocities,
        det_boxes[:, 4],
        config.inertia,
    )
    cues["direction"] = direction
    total = geometric + direction
    if dets.embeddings is not None and len(tracks) and rows.size:
        dim = dets.embeddings.shape[1]
        track_embeddings = np.array(
            [t.embedding if t.embedding is not None else np.zeros(dim) for t in tracks]
        )
        similarity = cosine_similarity(dets.embeddings[rows], track_embeddings)
        if config.appearance_needs_overlap:
            similarity[geometric <= 0] = 0.0
        weight = adaptive_appearance_weight(similarity, config.appearance_weight, config.appearance_aw_param)
        appearance = similarity * weight
        cues["appearance"] = similarity
        cues["appearance_weight"] = weight
        total = total + appearance
    cues["total"] = total
    return cues
