"""TrackEval's Count metric: detections and distinct ids after preprocessing, and frames."""

from __future__ import annotations

from tracker.metrics.preprocess import EvalData

FIELDS = ("Dets", "GT_Dets", "IDs", "GT_IDs", "Frames")
"""Sequences combine by summing these. TrackEval reports Frames per sequence only, not in COMBINED_SEQ;
the sum (every frame evaluated) is kept here so that a combination has the fields of its parts."""


def count(data: EvalData) -> dict[str, float]:
    """Dets, GT_Dets, IDs, GT_IDs and Frames (seqLength) of one preprocessed sequence."""
    return {
        "Dets": data.num_tracker_dets,
        "GT_Dets": data.num_gt_dets,
        "IDs": data.num_tracker_ids,
        "GT_IDs": data.num_gt_ids,
        "Frames": len(data.frames),
    }
