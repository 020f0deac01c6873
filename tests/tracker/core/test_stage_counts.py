"""Each stage's pair counts (FrameResult.stages): what it compared, what the boxes and its own cue let
through, what it matched; the same traced or not, and the same read back from the trace."""

from __future__ import annotations

import numpy as np

from tests.helpers.scenes import Walker, frame_inputs
from tracker.config import GRASPTRACK
from tracker.grasptrack import GraspTracker
from tracker.stage_counts import StageCounts, add_counts, counts_of_trace

# Two walkers cross; a third stays apart: every stage has pairs, some candidates and some matches.
WALKERS = [
    Walker(40, 40, 40, 100, 5.0, 3.0),
    Walker(160, 45, 40, 95, 7.0, -3.0),
    Walker(250, 60, 30, 80, 9, 0),
]


def test_hand_counted_stage() -> None:
    cues = {"iou2d": np.array([[0.5, 0.1], [0.3, 0.0]]), "voxel_iou": np.array([[0.0, 0.2], [0.31, 0.0]])}
    counts = StageCounts.of(cues, "voxel_iou", 0.3, matches=1)
    assert counts == StageCounts(pairs=4, box_candidates=2, past_gate=1, matches=1)
    assert not counts.cannot_match
    assert StageCounts.of(cues, "iou2d", 0.3, 2) == StageCounts(4, 2, 2, 2)
    blind = StageCounts.of({"iou2d": cues["iou2d"], "voxel_iou": np.zeros((2, 2))}, "voxel_iou", 0.3, 0)
    assert blind.cannot_match and not StageCounts().cannot_match  # no candidates: nothing to say


def test_counts_are_the_same_traced_or_not_and_from_the_trace() -> None:
    for config in (
        GRASPTRACK,
        GRASPTRACK.replace(association="iou2d"),
        GRASPTRACK.replace(association="mask_iou"),
    ):
        traced, untraced = GraspTracker(config, trace=True), GraspTracker(config)
        totals: dict[str, StageCounts] = {}
        for frame in range(40):
            # Every fifth frame the third walker scores low: the BYTE stage takes it.
            scores = np.array([0.9, 0.9, 0.9 if frame % 5 else 0.4])
            inputs = frame_inputs(WALKERS, frame, scores=scores)
            a, b = traced.update(inputs), untraced.update(inputs)
            assert a.stages == b.stages
            assert a.stages == counts_of_trace(a.trace.stages, config.iou_threshold)
            totals = add_counts(totals, a.stages)
        assert list(totals) == ["high", "low"] and totals["low"].matches > 0
        assert totals["high"].pairs >= totals["high"].box_candidates >= totals["high"].matches > 0
