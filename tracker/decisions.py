"""Which track took each detection of a frame, and what decided it: read off a FrameTrace, once, for the
recording (mask and box ids), replay's tables and the diff."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker.trace import FrameTrace

BIRTH = "birth"
"""What decided a detection that no stage matched and that started a track."""


@dataclass(frozen=True)
class Decisions:
    track_ids: np.ndarray
    """(N,) per detection row: the track it was matched to or started, -1 for none."""
    decided_by: tuple[str, ...]
    """Per detection row: the stage that matched it (high, low, ocr), BIRTH, or "" (left unassigned)."""

    def row_of_track(self, track_id: int) -> int:
        """The detection the track took at this frame, -1 for none."""
        rows = np.flatnonzero(self.track_ids == track_id)
        return int(rows[0]) if rows.size else -1


def decisions(trace: FrameTrace) -> Decisions:
    track_ids = np.full(trace.detections.boxes.shape[0], -1, np.int64)
    decided_by = [""] * track_ids.size
    for stage in trace.stages:
        for row, track_id in stage.matches.tolist():
            track_ids[row], decided_by[row] = track_id, stage.name
    for event in trace.events:
        if event.kind == "birth" and event.det_index >= 0:
            track_ids[event.det_index], decided_by[event.det_index] = event.track_id, BIRTH
    return Decisions(track_ids, tuple(decided_by))
