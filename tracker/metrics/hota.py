"""HOTA (Luiten et al., IJCV 2021) and its sub-metrics, per localisation threshold alpha, as TrackEval.

Each frame's gt and tracker boxes are matched by Hungarian assignment maximising
global-alignment x IoU, where the global alignment of a (gt id, tracker id) pair is a Jaccard score of
how much the two ids overlap over the whole sequence, before any unique matching. That one matching is
then thresholded at each alpha: a matched pair with IoU >= alpha - eps is a TP at that alpha.
"""

from __future__ import annotations

import numpy as np

from tracker.hungarian import linear_sum_assignment
from tracker.metrics.preprocess import EvalData
from tracker.metrics.similarity import EPS

ALPHAS = np.arange(0.05, 0.99, 0.05)
"""The 19 localisation thresholds 0.05..0.95 (TrackEval's arange, so values such as 0.15000000000000002)."""
COUNT_FIELDS = ("HOTA_TP", "HOTA_FN", "HOTA_FP")
ARRAY_FIELDS = ("HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr", "LocA", "OWTA")

_LOCA_FLOOR = 1e-10
"""TrackEval floors LocA's numerator and denominator so that no match gives LocA = 1."""


def hota(data: EvalData) -> dict[str, np.ndarray]:
    """The per-alpha arrays (ARRAY_FIELDS and COUNT_FIELDS) of one preprocessed sequence."""
    gt_count = data.gt_id_counts.astype(float)[:, None]
    tracker_count = data.tracker_id_counts.astype(float)[None, :]
    alignment = _global_alignment(data, gt_count, tracker_count)

    tp, fn, fp, loc_sum = (np.zeros(len(ALPHAS)) for _ in range(4))
    matches = np.zeros((len(ALPHAS), data.num_gt_ids, data.num_tracker_ids))
    for gt_ids, tracker_ids, similarity in zip(data.gt_ids, data.tracker_ids, data.similarity, strict=True):
        if len(gt_ids) == 0 or len(tracker_ids) == 0:
            fn += len(gt_ids)
            fp += len(tracker_ids)
            continue
        score = alignment[gt_ids[:, None], tracker_ids[None, :]] * similarity
        rows, cols = linear_sum_assignment(-score)
        matched_similarity = similarity[rows, cols]
        is_match = matched_similarity[None, :] >= ALPHAS[:, None] - EPS  # (alphas, matched pairs)
        match_count = is_match.sum(axis=1)
        tp += match_count
        fn += len(gt_ids) - match_count
        fp += len(tracker_ids) - match_count
        loc_sum += (is_match * matched_similarity).sum(axis=1)
        matches[:, gt_ids[rows], tracker_ids[cols]] += is_match

    # Association scores per (gt id, tracker id) pair, averaged over the TP detections of each alpha.
    weight = np.maximum(1, tp)
    ass_a = np.sum(matches * (matches / np.maximum(1, gt_count + tracker_count - matches)), axis=(1, 2))
    ass_re = np.sum(matches * (matches / np.maximum(1, gt_count)), axis=(1, 2))
    ass_pr = np.sum(matches * (matches / np.maximum(1, tracker_count)), axis=(1, 2))
    return hota_from_counts(tp, fn, fp, ass_a / weight, ass_re / weight, ass_pr / weight, loc_sum)


def _global_alignment(data: EvalData, gt_count: np.ndarray, tracker_count: np.ndarray) -> np.ndarray:
    """(G, T) Jaccard overlap of each id pair over the sequence, each frame's IoU normalised by the row
    and column sums so that a box shared between several candidates counts once."""
    overlap = np.zeros((data.num_gt_ids, data.num_tracker_ids))
    for gt_ids, tracker_ids, similarity in zip(data.gt_ids, data.tracker_ids, data.similarity, strict=True):
        if len(gt_ids) == 0 or len(tracker_ids) == 0:
            continue
        denominator = similarity.sum(0)[None, :] + similarity.sum(1)[:, None] - similarity
        share = np.divide(similarity, denominator, out=np.zeros_like(similarity), where=denominator > EPS)
        overlap[gt_ids[:, None], tracker_ids[None, :]] += share
    return overlap / (gt_count + tracker_count - overlap)


def hota_from_counts(
    tp: np.ndarray,
    fn: np.ndarray,
    fp: np.ndarray,
    ass_a: np.ndarray,
    ass_re: np.ndarray,
    ass_pr: np.ndarray,
    loc_sum: np.ndarray,
) -> dict[str, np.ndarray]:
    """All per-alpha arrays from the detection counts, the association scores and the summed TP IoU;
    shared by one sequence and a combination of sequences."""
    det_re = tp / np.maximum(1, tp + fn)
    det_a = tp / np.maximum(1, tp + fn + fp)
    return {
        "HOTA": np.sqrt(det_a * ass_a),
        "DetA": det_a,
        "AssA": ass_a,
        "DetRe": det_re,
        "DetPr": tp / np.maximum(1, tp + fp),
        "AssRe": ass_re,
        "AssPr": ass_pr,
        "LocA": np.maximum(_LOCA_FLOOR, loc_sum) / np.maximum(_LOCA_FLOOR, tp),
        "OWTA": np.sqrt(det_re * ass_a),
        "HOTA_TP": tp,
        "HOTA_FN": fn,
        "HOTA_FP": fp,
    }


def hota_summary(per_alpha: dict[str, np.ndarray]) -> dict[str, float]:
    """TrackEval's scalar HOTA fields: the mean over alphas of each array, and the alpha = 0.05 values."""
    summary = {name: float(np.mean(per_alpha[name])) for name in ARRAY_FIELDS}
    summary["HOTA(0)"] = float(per_alpha["HOTA"][0])
    summary["LocA(0)"] = float(per_alpha["LocA"][0])
    summary["HOTALocA(0)"] = summary["HOTA(0)"] * summary["LocA(0)"]
    return summary
