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

from tracker.config import TrackerConfig
from tracker.cues import adaptive_appearance_weight, cosine_similarity, direction_cost, iou2d, motion_points
from tracker.mask_iou import mask_iou_matrix
from tracker.measurement import MeasuredDetections, TrackShapes
from tracker.trace import GEOMETRIC_CUE
from tracker.track import Track
from tracker.voxels import voxel_iou_matrix


def geometric_cues(
    config: TrackerConfig,
    voxel_size: float,
    dets: MeasuredDetections,
    rows: np.ndarray,
    track_boxes: np.ndarray,
    track_shapes: TrackShapes,
) -> dict[str, np.ndarray]:
    """The stage's geometric cue and, when tracing, the others whose inputs exist, between the detections
    of input `rows` and tracks given by their (C, 4) boxes and shapes (one per box): 2D box IoU, mask
    IoU of the pixel sets, voxel IoU of the clouds.

    The other cues are computed only for the trace (so that runs can be compared pair by pair and cue by
    cue, and a stage re-solved with another cue: tracker.counterfactual), each as a run deciding with it
    would compute it (the empty-shape fallback included); they never enter the decision.
    """
    voxel, mask = config.association == "voxel", config.association == "mask_iou"
    # 2D IoU always: the geometric cue of 2D runs, the empty-shape fallback and the depth-quality
    # diagnostic of the others, and the other runs' cue in a trace.
    cues: dict[str, np.ndarray] = {"iou2d": iou2d(dets.boxes[rows, :4], track_boxes)}
    nothing = rows.size == 0 or track_boxes.shape[0] == 0
    # Without detections or tracks (e.g. a frame without detections) no shape was built, none needed.
    if dets.masks is not None and track_shapes.masks is not None:
        det_masks = dets.masks.subset(rows)
        overlap = (
            np.zeros((rows.size, track_boxes.shape[0]))
            if nothing
            else mask_iou_matrix(det_masks, track_shapes.masks)
        )
        if config.empty_cloud == "iou2d":
            # Without a pixel on either side the box is the only geometry known: take its 2D IoU.
            empty = (det_masks.areas == 0)[:, None] | (track_shapes.masks.areas == 0)[None, :]
            overlap = np.where(empty, cues["iou2d"], overlap)
        cues["mask_iou"] = overlap
    elif mask and not nothing:
        raise ValueError("mask IoU association needs masks (or box projection) for detections and tracks")
    elif mask:
        cues["mask_iou"] = np.zeros((rows.size, track_boxes.shape[0]))
    if nothing:
        if voxel or (dets.clouds is not None and track_shapes.clouds is not None):
            cues["voxel_iou"] = np.zeros((rows.size, track_boxes.shape[0]))
    elif dets.clouds is not None and track_shapes.clouds is not None:
        det_clouds, track_clouds = dets.clouds.subset(rows), track_shapes.clouds
        overlap = voxel_iou_matrix(det_clouds, track_clouds, voxel_size, config.voxel_grid)
        if config.empty_cloud == "iou2d":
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
    track_shapes: TrackShapes,
) -> dict[str, np.ndarray]:
    """Stage 1's cues between the detections of input `rows` and every track at its predicted box: the
    geometric ones, the direction consistency (OC-SORT's OCM, or DOCM in 3D), with appearance the cosine
    similarity and its adaptive weight, and `total`, the similarity the solver maximises (the geometric
    cue + direction + weighted appearance)."""
    det_boxes = dets.boxes[rows]
    cues = geometric_cues(config, voxel_size, dets, rows, predicted, track_shapes)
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
            # Kept as it was: zeroed under another geometric cue it would differ (counterfactuals).
            cues["appearance_raw"] = similarity.copy()
            similarity[geometric <= 0] = 0.0
        weight = adaptive_appearance_weight(similarity, config.appearance_weight, config.appearance_aw_param)
        appearance = similarity * weight
        cues["appearance"] = similarity
        cues["appearance_weight"] = weight
        total = total + appearance
    cues["total"] = total
    return cues
