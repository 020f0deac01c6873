"""Counterfactuals: a traced association stage re-solved with another geometric cue in place of its own, on
the run's own state at that frame: the same detections and tracks (the stage's rows and columns), the
same gate threshold, direction and appearance terms, and the same solver and policy (OC-SORT's one-hit
shortcut and gate in stage 1, the leftover assignment in BYTE and OCR). Re-solved with the stage's own
cue it gives the stage's own matches, to the bit (tested on every stage of whole scenarios).

So for an ID switch one can ask of each cue: would the object have stayed with its previous track? The
answer is local: the stages after the re-solved one are not re-run (their rows and columns would differ,
and the trace holds only the ones that happened).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from tracker.assignment import associate_first_stage, associate_leftover
from tracker.config import TrackerConfig
from tracker.cues import adaptive_appearance_weight
from tracker.trace import StageTrace

Verdict = Literal["kept", "same", "other", "unmatched", "unknown"]
"""What a switch's detection would have done with another cue: stayed with its previous track (`kept`),
gone to the same new track (`same`; for a birth: started a track again), to another track (`other`),
to no track in its stage (`unmatched`: later stages, unknown here, would have seen it), or `unknown`
(the stage has no matrix of that cue: no clouds or masks on this input)."""
VERDICTS: tuple[Verdict, ...] = ("kept", "same", "other", "unmatched", "unknown")


def stage_total(stage: StageTrace, cue: str, config: TrackerConfig) -> np.ndarray:
    """Stage 1's total similarity with `cue` as its geometric term, in the tracker's own arithmetic
    (tracker.stage_cues.first_stage_cues): cue + direction + the weighted appearance."""
    geometric = stage.cues[cue]
    total = geometric + stage.cues["direction"]
    similarity = stage.cues.get("appearance_raw", stage.cues.get("appearance"))
    if similarity is not None:
        similarity = similarity.copy()
        if config.appearance_needs_overlap:
            similarity[geometric <= 0] = 0.0
        weight = adaptive_appearance_weight(similarity, config.appearance_weight, config.appearance_aw_param)
        total = total + similarity * weight
    return total


def resolve(stage: StageTrace, cue: str, config: TrackerConfig) -> np.ndarray:
    """(K, 2) [detection row, track id] the stage matches when `cue` gates and assigns it; KeyError when
    the stage has no matrix of that cue."""
    geometric = stage.cues[cue]
    if stage.name == "high":
        kept = associate_first_stage(geometric, stage_total(stage, cue, config), config.iou_threshold).matches
    else:
        kept, _ = associate_leftover(geometric, config.iou_threshold)
    return np.stack([stage.det_rows[kept[:, 0]], stage.track_ids[kept[:, 1]]], axis=1).reshape(-1, 2)


def verdict(
    stages: Sequence[StageTrace],
    decided_by: str,
    det_row: int,
    prev_track: int,
    new_track: int,
    cue: str,
    config: TrackerConfig,
) -> Verdict:
    """Where the switch's detection (det_row, given to new_track by the stage `decided_by`, or born when
    it is "birth") goes with `cue`: the deciding stage re-solved; for a birth, each stage that saw the
    detection, in order, until one matches it (none: it is born again, `same`)."""
    if decided_by == "birth":
        seen = [s for s in stages if det_row in s.det_rows]
        for stage in seen:
            if cue not in stage.cues:
                return "unknown"
            taken = _track_of(resolve(stage, cue, config), det_row)
            if taken is not None:
                return "kept" if taken == prev_track else "other"
        return "same"
    stage = next((s for s in stages if s.name == decided_by), None)
    if stage is None or cue not in stage.cues:
        return "unknown"
    taken = _track_of(resolve(stage, cue, config), det_row)
    if taken is None:
        return "unmatched"
    return "kept" if taken == prev_track else "same" if taken == new_track else "other"


def _track_of(matches: np.ndarray, det_row: int) -> int | None:
    hits = matches[matches[:, 0] == det_row, 1]
    return int(hits[0]) if hits.size else None
