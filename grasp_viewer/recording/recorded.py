"""What a recording holds, in plain types: the results rows, track spans and events it lists, a track's
filter over its life, its covariance ellipsoid, and the recording's properties. The reader (reader.py)
answers in these and in the tracker's own trace types."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.trace import TrackTrace


class ResultRow(NamedTuple):
    """One MOT results row; `format_results(row[:3] for row in rows)` writes the run's results file."""

    frame: int
    track_id: int
    box: np.ndarray
    """x1, y1, x2, y2 float64, exactly as the tracker reported it."""
    score: float


class TrackSpan(NamedTuple):
    """A track's life in a recording: its first and last live frame."""

    track_id: int
    first_frame: int
    last_frame: int
    """The frames where the track was alive (predicted by the tracker), reported or not."""


@dataclass(frozen=True)
class RecordedEvent:
    """One event of a recording: a tracker event (birth, death, lost, reupdated, recovered) or an ID switch
    against ground truth."""

    frame: int
    kind: str
    """birth, death, lost, reupdated, recovered, id_switch."""
    track_id: int
    """The track concerned (for id_switch: the new track id)."""
    det_index: int
    gt_id: int
    """Ground-truth id of an id_switch, else -1."""
    prev_track_id: int
    """Track id before an id_switch, else -1."""
    prev_match_frame: int
    """The frame where an id_switch's GT object was last matched (to prev_track_id), else -1."""
    detail: str


@dataclass(frozen=True)
class TrackSeries:
    """A track's Kalman filter over its life, one row per frame (for plots and replay)."""

    track_id: int
    frames: np.ndarray
    state: np.ndarray
    """(F, n) predicted states."""
    covariance: np.ndarray
    """(F, n, n) predicted covariances."""
    posterior_state: np.ndarray
    """(F, n); NaN rows where the track was deleted."""
    posterior_covariance: np.ndarray
    predicted_box: np.ndarray
    last_observation: np.ndarray
    noise_scale: np.ndarray
    occlusion: np.ndarray
    age: np.ndarray
    hit_streak: np.ndarray
    time_since_update: np.ndarray

    def at(self, frame: int) -> TrackTrace | None:
        """The track at one frame as the tracker traced it, without its cloud (see points())."""
        hits = np.flatnonzero(self.frames == frame)
        if hits.size == 0:
            return None
        i = int(hits[-1])
        deleted = bool(np.isnan(self.posterior_state[i]).all())
        return TrackTrace(
            track_id=self.track_id,
            predicted_box=self.predicted_box[i],
            state=self.state[i],
            covariance=self.covariance[i],
            noise_scale=float(self.noise_scale[i]),
            occlusion=float(self.occlusion[i]),
            age=int(self.age[i]),
            hit_streak=int(self.hit_streak[i]),
            time_since_update=int(self.time_since_update[i]),
            last_observation=self.last_observation[i],
            cloud=np.empty((0, 3), np.float32),
            posterior_state=None if deleted else self.posterior_state[i],
            posterior_covariance=None if deleted else self.posterior_covariance[i],
        )


@dataclass(frozen=True)
class Ellipsoid:
    """A track's covariance ellipsoid in the camera frame (half-axes in sigmas times the std devs)."""

    centre: np.ndarray
    half_sizes: np.ndarray
    rotation_xyzw: np.ndarray


@dataclass(frozen=True)
class RecordingProperties:
    """What a recording says about itself: the run's config, sequence, camera, mode, depth unit and voxel
    edge, versions, the caller's properties and how the run ended."""

    config: dict[str, Any]
    """The tracker config exactly as given (TrackerConfig.from_dict accepts it)."""
    sequence: SequenceInfo
    source: str
    camera: Camera | None
    mode: str
    """full or light."""
    depth_unit: str
    voxel_size: float
    """The voxel edge the tracker used, in depth_unit (the configured value or the unit's default)."""
    versions: dict[str, str]
    run: dict[str, Any]
    """The writer's extra properties (preset, variant, ...)."""
    status: str
    """complete, interrupted (Ctrl-C), failed (an exception) or killed (no footer, no end mark)."""
