"""Linear assignment with OC-SORT's gating conventions.

`solve` maximises a similarity with LAPJV (lap, extend_cost=True), as the reference OC-SORT does.
`associate_first_stage` is OC-SORT's stage-1 policy: take the pairs directly when the geometric cue has
at most one hit above threshold per row and column, otherwise solve on the total similarity; then
drop every assigned pair whose geometric cue is below the threshold. The unmatched-detection order it
returns (unassigned rows ascending, then gated rows in row order) is the reference's, and it decides
the order in which new tracks are born.
"""

from __future__ import annotations

from dataclasses import dataclass

import lap
import numpy as np


def solve(similarity: np.ndarray) -> np.ndarray:
    """Maximum-similarity assignment: (K, 2) int64 [row, col] pairs in row order."""
    if similarity.size == 0:
        return np.empty((0, 2), np.int64)
    _, row_to_col, _ = lap.lapjv(-similarity, extend_cost=True)
    rows = np.flatnonzero(row_to_col >= 0)
    return np.stack([rows, row_to_col[rows]], axis=1).astype(np.int64)


def _complement(indices: np.ndarray, count: int) -> np.ndarray:
    """The indices in range(count) not in `indices`, ascending."""
    taken = np.zeros(count, bool)
    taken[indices] = True
    return np.flatnonzero(~taken)


@dataclass
class Assignment:
    matches: np.ndarray
    """(K, 2) [row, col] kept."""
    unmatched_rows: np.ndarray
    unmatched_cols: np.ndarray
    rejected: np.ndarray
    """(J, 2) [row, col] assigned by the solver but below the gate."""
    shortcut: bool


def associate_first_stage(geometric: np.ndarray, total: np.ndarray, threshold: float) -> Assignment:
    """OC-SORT's stage-1 association on an (R, C) geometric cue and the total similarity."""
    n_rows, n_cols = geometric.shape
    shortcut = False
    if min(n_rows, n_cols) > 0:
        hits = geometric > threshold
        if hits.sum(axis=1).max() == 1 and hits.sum(axis=0).max() == 1:
            assigned = np.argwhere(hits).astype(np.int64)
            shortcut = True
        else:
            assigned = solve(total)
    else:
        assigned = np.empty((0, 2), np.int64)
    unassigned_rows = _complement(assigned[:, 0], n_rows)
    unassigned_cols = _complement(assigned[:, 1], n_cols)
    gated = geometric[assigned[:, 0], assigned[:, 1]] < threshold
    rejected = assigned[gated]
    return Assignment(
        matches=assigned[~gated],
        unmatched_rows=np.concatenate([unassigned_rows, rejected[:, 0]]).astype(np.int64),
        unmatched_cols=np.concatenate([unassigned_cols, rejected[:, 1]]).astype(np.int64),
        rejected=rejected,
        shortcut=shortcut,
    )


def associate_leftover(similarity: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """OC-SORT's BYTE/OCR stage: solve only if some pair exceeds the threshold, keep pairs >= threshold.

    Returns (kept (K, 2), rejected (J, 2)) as [row, col].
    """
    empty = np.empty((0, 2), np.int64)
    if similarity.size == 0 or similarity.max() <= threshold:
        return empty, empty
    assigned = solve(similarity)
    gated = similarity[assigned[:, 0], assigned[:, 1]] < threshold
    return assigned[~gated], assigned[gated]
