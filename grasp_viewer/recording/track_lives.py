"""Each track's life as a time span the viewer shows (a StateTimelineView lane per track): `tracked` on
the frames a detection updated it, `lost` while it coasts on its prediction, and a reset at its death,
which ends the lane. Only changes are written: a StateChange row at each frame the state changes.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import rerun as rr

from grasp_viewer.recording.layout import life_path
from grasp_viewer.recording.scene_geometry import track_colors
from tracker.trace import FrameTrace

TRACKED, LOST, ENDED = "tracked", "lost", ""
"""A track's states (ENDED, the empty state, is Rerun's reset: the lane ends)."""
LOST_COLOUR = (120, 120, 120)


def life_style(track_id: int) -> rr.StateConfiguration:
    """The lane's colours: the track's own while tracked, grey while lost (logged once, static)."""
    colour = tuple(int(c) for c in track_colors(np.array([track_id]))[0])
    return rr.StateConfiguration(
        values=[TRACKED, LOST], labels=["tracked", "lost (predicted only)"], colors=[colour, LOST_COLOUR]
    )


class TrackLives:
    """The state changes of every track, frame by frame."""

    def __init__(self) -> None:
        self._states: dict[int, str] = {}

    def changes(self, trace: FrameTrace, matched: np.ndarray) -> Iterator[tuple[int, str]]:
        """(track id, new state) for every track whose state changes at this frame: born, given a
        detection (`matched`: the track ids the frame's detections went to, tracker.decisions) or not,
        dead (its state ENDED)."""
        taken = set(matched[matched >= 0].tolist())
        live = {t.track_id: TRACKED if t.track_id in taken else LOST for t in trace.tracks}
        # A track born at this frame is not among the frame's (predicted) tracks yet.
        live |= {e.track_id: TRACKED for e in trace.events if e.kind == "birth"}
        for track_id in sorted(self._states.keys() - live.keys()):
            del self._states[track_id]
            yield track_id, ENDED
        for track_id, state in live.items():
            if self._states.get(track_id) != state:
                self._states[track_id] = state
                yield track_id, state

    @staticmethod
    def path(track_id: int) -> str:
        return life_path(track_id)
