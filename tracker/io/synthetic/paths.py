"""Trajectories on the ground plane, sampled per frame, and the Walker built from one.

Paths are functions of time so a scenario can be rendered for more frames than its default: walkers
keep walking (off screen, eventually) instead of stopping.
"""

from __future__ import annotations

import math

import numpy as np

from tracker.io.synthetic.scene import FigureLook, Walker

STRIDE_M = 1.4
"""Ground covered by one full gait cycle (two steps) at a normal walking pace."""


def frame_times(length: int, frame_rate: float) -> np.ndarray:
    """Seconds since frame 1 of frames 1..length."""
    return np.arange(length, dtype=np.float64) / frame_rate


def polyline_walk(
    points_xy: np.ndarray, speed_mps: float, times: np.ndarray, offset_m: float = 0.0
) -> np.ndarray:
    """(T, 2) positions at constant speed along a polyline; before and after it, along its end segments.

    offset_m is the distance along the polyline at time 0 (negative: the walker starts before the first
    point, on the extension of the first segment).
    """
    points = np.asarray(points_xy, dtype=np.float64)
    segments = np.diff(points, axis=0)
    lengths = np.linalg.norm(segments, axis=1)
    if points.shape[0] < 2 or (lengths <= 0).any():
        raise ValueError("a polyline walk needs at least two distinct consecutive points")
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    distance = offset_m + speed_mps * times
    # Segment of each distance; the first and last segments extend beyond the ends.
    segment = np.clip(np.searchsorted(starts, distance, side="right") - 1, 0, lengths.size - 1)
    along = (distance - starts[segment]) / lengths[segment]
    return points[segment] + along[:, None] * segments[segment]


def lissajous_path(
    centre_xy: tuple[float, float],
    amplitude_m: tuple[float, float],
    frequency_hz: tuple[float, float],
    phase_rad: tuple[float, float],
    times: np.ndarray,
) -> np.ndarray:
    """(T, 2) positions x = cx + ax sin(2 pi fx t + px), y likewise: fast, curving, non-linear motion."""
    centre = np.asarray(centre_xy, dtype=np.float64)
    amplitude = np.asarray(amplitude_m, dtype=np.float64)
    frequency = np.asarray(frequency_hz, dtype=np.float64)
    phase = np.asarray(phase_rad, dtype=np.float64)
    return centre + amplitude * np.sin(2.0 * math.pi * frequency * times[:, None] + phase)


def make_walker(person_id: int, look: FigureLook, ground_xy: np.ndarray, swing_deg: float = 14.0) -> Walker:
    """A walker facing where it goes, its gait phase advancing with the distance it covers."""
    ground_xy = np.asarray(ground_xy, dtype=np.float64)
    velocity = np.gradient(ground_xy, axis=0) if ground_xy.shape[0] > 1 else np.zeros_like(ground_xy)
    speed = np.linalg.norm(velocity, axis=1)
    moving = speed > 1e-6
    heading = np.arctan2(velocity[:, 1], velocity[:, 0])
    if moving.any():
        # A standing walker keeps facing where it last went (or will first go).
        last_moving = np.maximum.accumulate(np.where(moving, np.arange(moving.size), -1))
        last_moving = np.where(last_moving < 0, int(np.flatnonzero(moving)[0]), last_moving)
        heading = heading[last_moving]
    else:
        heading = np.full(moving.size, -math.pi / 2.0)  # facing the camera
    step = np.concatenate([[0.0], np.linalg.norm(np.diff(ground_xy, axis=0), axis=1)])
    gait_phase = 2.0 * math.pi * np.cumsum(step) / STRIDE_M
    return Walker(person_id, look, ground_xy, heading, gait_phase, swing_deg)
