"""Identity metrics (IDF1, IDP, IDR; Ristani et al. 2016) as TrackEval computes them.

Each gt id is assigned at most one tracker id over the whole sequence so that the number of frames where
the pair overlaps with IoU >= 0.5 (IDTP) is largest. TrackEval states this as a minimum-cost assignment of
IDFN + IDFP on a matrix padded with dummy ids; since IDFN + IDFP = gt dets + tracker dets - 2 IDTP for any
assignment, the same optimum is a maximum-weight matching on the pair overlap counts, solved here.
"""

from __future__ import annotations

import numpy as np

from tracker.hungarian import linear_sum_assignment
from tracker.metrics.preprocess import EvalData

THRESHOLD = 0.5


def identity(data: EvalData) -> dict[str, float]:
    """IDF1, IDR, IDP, IDTP, IDFN, IDFP of one preprocessed sequence."""
    overlap = np.zeros((data.num_gt_ids, data.num_tracker_ids))
    for gt_ids, tracker_ids, similarity in zip(data.gt_ids, data.tracker_ids, data.similarity, strict=True):
        # No epsilon here: TrackEval's Identity tests IoU >= 0.5 exactly.
        gt_rows, tracker_cols = np.nonzero(similarity >= THRESHOLD)
        overlap[gt_ids[gt_rows], tracker_ids[tracker_cols]] += 1
    rows, cols = linear_sum_assignment(-overlap)
    idtp = int(overlap[rows, cols].sum())
    return identity_from_counts(idtp, data.num_gt_dets - idtp, data.num_tracker_dets - idtp)


def identity_from_counts(idtp: int, idfn: int, idfp: int) -> dict[str, float]:
    """Every Identity field from the counts; shared by one sequence and a combination of sequences."""
    return {
        "IDF1": idtp / max(1.0, idtp + 0.5 * idfp + 0.5 * idfn),
        "IDR": idtp / max(1.0, idtp + idfn),
        "IDP": idtp / max(1.0, idtp + idfp),
        "IDTP": int(idtp),
        "IDFN": int(idfn),
        "IDFP": int(idfp),
    }
