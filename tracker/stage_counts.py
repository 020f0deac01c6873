"""StageCounts: how each association stage went, per frame or summed over a run, traced or not: the pairs it
compared, how many of them the boxes alone would let through, how many its own cue let through, and how
many it matched. A stage whose boxes offer candidates that its cue never lets through cannot match at all
(voxel IoU on clouds from two frames' relative depth, in OCR): `cannot_match` says so, and a run warns.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tracker.trace import StageTrace


@dataclass(frozen=True)
class StageCounts:
    """Pair counts of one stage (on a frame, or summed over a run's frames)."""

    pairs: int = 0
    """(detection, track) pairs the stage compared."""
    box_candidates: int = 0
    """Of them, those whose 2D box IoU reaches the gate: the pairs box IoU would let through."""
    past_gate: int = 0
    """Those the stage's own geometric cue lets through (cue >= iou_threshold)."""
    matches: int = 0
    """The matches the stage made."""

    @classmethod
    def of(cls, cues: Mapping[str, np.ndarray], cue: str, threshold: float, matches: int) -> StageCounts:
        return cls(
            pairs=int(cues[cue].size),
            box_candidates=int(np.count_nonzero(cues["iou2d"] >= threshold)),
            past_gate=int(np.count_nonzero(cues[cue] >= threshold)),
            matches=int(matches),
        )

    def __add__(self, other: StageCounts) -> StageCounts:
        return StageCounts(
            *(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self))
        )

    @property
    def cannot_match(self) -> bool:
        """The boxes offered candidates, and the stage's cue let none of them through."""
        return self.box_candidates > 0 and self.past_gate == 0

    def describe(self) -> str:
        return (
            f"{self.pairs} pairs, {self.box_candidates} box candidates, {self.past_gate} past the gate, "
            f"{self.matches} matched"
        )


def counts_of_trace(stages: Sequence[StageTrace], threshold: float) -> dict[str, StageCounts]:
    """The counts of traced stages (a run's traces or a recording's): what the tracker counted."""
    return {s.name: StageCounts.of(s.cues, s.geometric_cue, threshold, s.matches.shape[0]) for s in stages}


def add_counts(total: Mapping[str, StageCounts], frame: Mapping[str, StageCounts]) -> dict[str, StageCounts]:
    """Stage name -> counts summed, stages in the order they first ran."""
    summed = dict(total)
    for name, counts in frame.items():
        summed[name] = summed.get(name, StageCounts()) + counts
    return summed
