"""The parts of a FrameTrace, built from the tracker's state while an update runs (only when tracing).

Each builder copies what it keeps, so a trace still holds this frame's values after later updates.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tracker.clouds import EMPTY_CLOUD, CloudSet
from tracker.measurement import MeasuredDetections
from tracker.trace import (
    DETECTION_TIER_HIGH,
    DETECTION_TIER_LOW,
    DetectionTrace,
    StageName,
    StageTrace,
    TrackTrace,
)
from tracker.track import Track


def track_trace(track: Track, predicted_box: np.ndarray) -> TrackTrace:
    """The track as the stages see it, just after this frame's prediction (its cloud comes later)."""
    return TrackTrace(
        track_id=track.id,
        predicted_box=predicted_box,
        state=track.kf.x.copy(),
        covariance=track.kf.P.copy(),
        noise_scale=track.kf.noise_scale,
        occlusion=track.occlusion,
        age=track.age,
        hit_streak=track.hit_streak,
        time_since_update=track.time_since_update,
        last_observation=track.last_observation.copy(),
        cloud=EMPTY_CLOUD,
    )


def finish_track_traces(traces: list[TrackTrace], tracks: Sequence[Track], clouds: CloudSet | None) -> None:
    """Add each traced track's stage 1-2 cloud (one per trace, in order) and, for the tracks still alive,
    the state after this frame's update."""
    alive = {t.id: t for t in tracks}
    for i, trace in enumerate(traces):
        if clouds is not None:
            trace.cloud = clouds.cloud(i)
        track = alive.get(trace.track_id)
        if track is not None:
            trace.posterior_state = track.kf.x.copy()
            trace.posterior_covariance = track.kf.P.copy()


def detection_trace(dets: MeasuredDetections) -> DetectionTrace:
    """The frame's detections with their tier (high, low or dropped) and what was measured on them."""
    tier = np.zeros(dets.boxes.shape[0], np.int8)
    tier[dets.low_rows] = DETECTION_TIER_LOW
    tier[dets.high_rows] = DETECTION_TIER_HIGH
    clouds = [] if dets.clouds is None else dets.clouds.as_list()
    return DetectionTrace(
        boxes=dets.boxes.copy(),
        tier=tier,
        depth=dets.depths.copy(),
        occlusion=dets.occlusion.copy(),
        occluder=dets.occluder.copy(),
        clouds=list(clouds),
    )


def stage_trace(
    name: StageName,
    det_rows: np.ndarray,
    tracks: Sequence[Track],
    cues: dict[str, np.ndarray],
    geometric_cue: str,
    iou_threshold: float,
    kept: np.ndarray,
    rejected: np.ndarray,
    shortcut: bool,
) -> StageTrace:
    """One stage as decided: its rows (input detection rows) and columns (tracks, named by id), every cue
    matrix, the gate on the geometric cue, and the kept and gated [row, column] pairs as [row, track id]."""
    track_ids = np.array([t.id for t in tracks], dtype=np.int64)

    def pairs(indices: np.ndarray) -> np.ndarray:
        return (
            np.stack([det_rows[indices[:, 0]], track_ids[indices[:, 1]]], axis=1)
            .reshape(-1, 2)
            .astype(np.int64)
        )

    return StageTrace(
        name=name,
        det_rows=det_rows.astype(np.int64),
        track_ids=track_ids,
        cues={k: np.asarray(v, dtype=np.float64).copy() for k, v in cues.items()},
        geometric_cue=geometric_cue,
        gate=cues[geometric_cue] >= iou_threshold,
        shortcut=shortcut,
        matches=pairs(kept),
        rejected=pairs(rejected),
    )
