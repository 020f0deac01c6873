"""Builders for the metrics tests: ground truth and results tables from literal rows, in memory."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tracker.io.mot import GroundTruth, SequenceInfo, TrackResults
from tracker.metrics import SequenceMetrics, evaluate_sequence

GtRow = tuple
"""(frame, id, x, y, w, h) with optional consider flag, class, visibility (defaults 1, 1, 1)."""
ResultRow = tuple
"""(frame, id, x, y, w, h) with an optional column 8 (class, default -1)."""


def make_gt(rows: Sequence[GtRow]) -> GroundTruth:
    full = [(*row, *(1, 1, 1.0)[len(row) - 6 :]) for row in rows]
    table = np.array(full, dtype=np.float64).reshape(-1, 9)
    return GroundTruth(
        frames=table[:, 0].astype(np.int64),
        ids=table[:, 1].astype(np.int64),
        boxes=table[:, 2:6],
        consider=table[:, 6],
        classes=table[:, 7],
        visibility=table[:, 8],
        source=Path("gt.txt"),
        lines=np.arange(1, len(rows) + 1),
    )


def make_results(rows: Sequence[ResultRow]) -> TrackResults:
    full = [(*row, *(-1,)[len(row) - 6 :]) for row in rows]
    table = np.array(full, dtype=np.float64).reshape(-1, 7)
    return TrackResults(
        frames=table[:, 0].astype(np.int64),
        ids=table[:, 1].astype(np.int64),
        boxes=table[:, 2:6],
        scores=np.ones(len(rows)),
        source=Path("results.txt"),
        classes=table[:, 6],
        lines=np.arange(1, len(rows) + 1),
    )


def evaluate(
    gt_rows: Sequence[GtRow], result_rows: Sequence[ResultRow], length: int, benchmark: str = "MOT15"
) -> SequenceMetrics:
    info = SequenceInfo(name="case", length=length, width=640, height=480, frame_rate=25.0)
    return evaluate_sequence(make_gt(gt_rows), make_results(result_rows), info, benchmark)
