"""TrackEval's Count metric: detections and distinct ids, after preprocessing."""

from __future__ import annotations

from tracker.metrics.preprocess import EvalData

FIELDS = ("Dets", "GT_Dets", "IDs", "GT_IDs")


def count(data: EvalData) -> dict[str, float]:
    """Dets, GT_Dets, IDs, GT_IDs of one preprocessed sequence; sequences combine by summing them."""
    return {
        "Dets": data.num_tracker_dets,
        "GT_Dets": data.num_gt_dets,
        "IDs": data.num_tracker_ids,
        "GT_IDs": data.num_gt_ids,
    }
