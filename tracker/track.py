"""One track: its Kalman filter, observation history, motion direction, embedding, last cloud and mask.

Life-cycle bookkeeping (age, hits, hit_streak, time_since_update, the -1 placeholder observation) is
OC-SORT's, so reporting and deletion rules match the reference exactly.
"""

from __future__ import annotations

import math

import numpy as np

from tracker.kalman import BoxKalmanFilter, DepthNoise, box_to_z, state_to_box
from tracker.masks import InstanceMask

NO_OBSERVATION = np.full(5, -1.0)


class Track:
    def __init__(
        self,
        track_id: int,
        detection: np.ndarray,
        det_index: int,
        delta_t: int,
        depth: float = math.nan,
        depth_noise: DepthNoise | None = None,
        embedding: np.ndarray | None = None,
        cloud: np.ndarray | None = None,
        docm_depth_scale: float | None = None,
        mask: InstanceMask | None = None,
    ) -> None:
        """docm_depth_scale: with a value, motion directions are 3D (u, v, d * scale) (DOCM)."""
        self.id = track_id
        self.delta_t = delta_t
        self.with_depth = depth_noise is not None
        self.docm_depth_scale = docm_depth_scale
        z = box_to_z(detection[:4])
        if self.with_depth:
            z = np.append(z, depth)
        self.kf = BoxKalmanFilter(z, depth_noise)
        self.time_since_update = 0
        self.hits = 0
        self.hit_streak = 0
        self.age = 0
        # OC-SORT keeps the birth detection out of the observation history: the placeholder stays until
        # the first match, and a newborn track is reported from its filter state.
        self.last_observation = NO_OBSERVATION.copy()
        self.last_depth = math.nan
        self.observations: dict[int, tuple[np.ndarray, float]] = {}
        self.velocity: np.ndarray | None = None
        self.embedding = embedding
        self.last_cloud = np.empty((0, 3), np.float32) if cloud is None else cloud
        self.last_mask = mask
        """The mask of the detection that last updated (or started) the track; None: its box is its shape."""
        self.last_mask_box = detection[:4].copy()
        """That detection's box (x1, y1, x2, y2)."""
        self.birth_detection = detection.copy()
        self.det_index = det_index
        """Input row of the detection that last updated (or started) the track in the current frame."""
        self.occlusion = 0.0

    # --- per-frame steps ----------------------------------------------------------------------------
    def predict(self) -> np.ndarray:
        """Advance one frame; returns the predicted x1, y1, x2, y2."""
        kf = self.kf
        vs = kf.area_velocity_index
        if kf.x[vs] + kf.x[2] <= 0:
            kf.x[vs] *= 0.0
        kf.predict()
        self.age += 1
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1
        self.det_index = -1
        return state_to_box(kf.x)

    def update(
        self,
        detection: np.ndarray,
        det_index: int,
        depth: float = math.nan,
        noise_scale: float = 1.0,
        occlusion: float = 0.0,
        embedding: np.ndarray | None = None,
        embedding_alpha: float = 1.0,
        cloud: np.ndarray | None = None,
        mask: InstanceMask | None = None,
    ) -> None:
        """Fuse a matched detection (5,) x1, y1, x2, y2, score with its depth, embedding, cloud and mask.

        With a depth state the observation history keeps the filtered depth after this update, not the
        raw mask mean, so DOCM's track directions come from the smoothed depth trajectory.
        """
        z = box_to_z(detection[:4])
        self.kf.update(np.append(z, depth) if self.with_depth else z)
        motion_depth = float(self.kf.x[4]) if self.with_depth else depth
        if self.last_observation.sum() >= 0:
            previous = self.last_observation
            previous_depth = self.last_depth
            for lag in range(self.delta_t, 0, -1):
                if self.age - lag in self.observations:
                    previous, previous_depth = self.observations[self.age - lag]
                    break
            self.velocity = self._direction(previous, previous_depth, detection, motion_depth)
        self.last_observation = detection
        self.last_depth = motion_depth
        self.observations[self.age] = (detection, motion_depth)
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1
        self.det_index = det_index
        # DANC: the scale set here applies to the next prediction (after ORU restored its own).
        self.kf.noise_scale = noise_scale
        self.occlusion = occlusion
        if embedding is not None:
            if self.embedding is None:
                self.embedding = embedding
            else:
                mixed = embedding_alpha * self.embedding + (1.0 - embedding_alpha) * embedding
                self.embedding = mixed / max(float(np.linalg.norm(mixed)), 1e-12)
        if cloud is not None:
            self.last_cloud = cloud
        self.last_mask = mask
        self.last_mask_box = detection[:4].copy()

    def mark_missed(self) -> None:
        self.kf.update(None)

    # --- views --------------------------------------------------------------------------------------
    def _direction(
        self, start: np.ndarray, start_depth: float, end: np.ndarray, end_depth: float
    ) -> np.ndarray:
        """Unit motion direction (dy, dx[, dd]) between two observations (OC-SORT's speed_direction).

        Scalar arithmetic for speed; the same operations as cues.unit_direction, so the results agree.
        """
        dy = (float(end[1]) + float(end[3])) / 2.0 - (float(start[1]) + float(start[3])) / 2.0
        dx = (float(end[0]) + float(end[2])) / 2.0 - (float(start[0]) + float(start[2])) / 2.0
        if self.docm_depth_scale is None:
            norm = math.sqrt(dy * dy + dx * dx) + 1e-6
            return np.array([dy / norm, dx / norm])
        dd = end_depth * self.docm_depth_scale - start_depth * self.docm_depth_scale
        if not math.isfinite(dd):
            dd = 0.0
        norm = math.sqrt(dy * dy + dx * dx + dd * dd) + 1e-6
        return np.array([dy / norm, dx / norm, dd / norm])

    @property
    def state_box(self) -> np.ndarray:
        return state_to_box(self.kf.x)

    @property
    def depth(self) -> float:
        """The filter's current depth estimate (NaN without a depth state)."""
        return float(self.kf.x[4]) if self.with_depth else math.nan

    def previous_observation(self) -> tuple[np.ndarray, float]:
        """OC-SORT's k_previous_obs: the observation delta_t..1 frames back, else the latest one."""
        if not self.observations:
            return NO_OBSERVATION, math.nan
        for lag in range(self.delta_t, 0, -1):
            if self.age - lag in self.observations:
                return self.observations[self.age - lag]
        return self.observations[max(self.observations)]

    def reported_box(self) -> np.ndarray:
        """The box OC-SORT outputs: the last observation, or the filter state before the first match."""
        if self.last_observation.sum() < 0:
            return self.state_box
        return self.last_observation[:4]
