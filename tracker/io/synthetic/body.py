"""The articulated figure: a person-like body as ellipsoids, posed for one frame of its walk.

An ellipsoid is a centre c and a matrix M whose columns are its semi-axes: its surface is
{c + M s : |s| = 1}. Proportions are those of a 1.7 m adult (head, torso, pelvis, two legs, two arms),
scaled vertically by height and sideways by build. Legs swing about the hips with the gait phase, arms
in opposition, and the body dips as the legs spread so the feet stay at the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tracker.io.synthetic.scene import Walker

NOMINAL_HEIGHT_M = 1.7


class Part(IntEnum):
    HEAD = 0
    TORSO = 1
    PELVIS = 2
    LEFT_LEG = 3
    RIGHT_LEG = 4
    LEFT_ARM = 5
    RIGHT_ARM = 6


# Body plan of the nominal figure in its own frame (x to its right, y forward, z up), metres:
# pivot (hip/shoulder for limbs, centre otherwise), semi-axes (lateral, forward, vertical), and for
# limbs the distance from the pivot to the limb's centre along the limb.
_PLAN: dict[Part, tuple[tuple[float, float, float], tuple[float, float, float], float]] = {
    Part.HEAD: ((0.0, 0.01, 1.585), (0.078, 0.092, 0.112), 0.0),
    Part.TORSO: ((0.0, 0.0, 1.22), (0.19, 0.115, 0.30), 0.0),
    Part.PELVIS: ((0.0, 0.0, 0.93), (0.165, 0.11, 0.12), 0.0),
    Part.LEFT_LEG: ((-0.09, 0.0, 0.92), (0.075, 0.085, 0.46), 0.455),
    Part.RIGHT_LEG: ((0.09, 0.0, 0.92), (0.075, 0.085, 0.46), 0.455),
    Part.LEFT_ARM: ((-0.235, 0.0, 1.45), (0.05, 0.055, 0.31), 0.30),
    Part.RIGHT_ARM: ((0.235, 0.0, 1.45), (0.05, 0.055, 0.31), 0.30),
}
_LIMB_SWING = {Part.LEFT_LEG: 1.0, Part.RIGHT_LEG: -1.0, Part.LEFT_ARM: -0.6, Part.RIGHT_ARM: 0.6}
_LEG_REACH_M = 0.915
"""Hip height above the ground of the nominal standing figure (pivot z minus the leg's bottom)."""


@dataclass(frozen=True)
class Ellipsoids:
    """K ellipsoids: centres (K, 3), semi-axis matrices (K, 3, 3) and the body part of each."""

    centres: np.ndarray
    axes: np.ndarray
    parts: np.ndarray


def _rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pose_figure(walker: Walker, frame_index: int) -> Ellipsoids:
    """The walker's body in world coordinates at a 0-based frame index."""
    look = walker.look
    vertical = look.height_m / NOMINAL_HEIGHT_M
    sideways = vertical * look.width_scale
    scale = np.array([sideways, sideways, vertical])
    heading = float(walker.heading_rad[frame_index])
    # Columns: the figure's right, forward and up directions in world coordinates.
    body_to_world = np.array(
        [
            [math.sin(heading), math.cos(heading), 0.0],
            [-math.cos(heading), math.sin(heading), 0.0],
            [0.0, 0.0, 1.0],
        ]
    )
    leg_swing = math.radians(walker.swing_deg) * math.sin(float(walker.gait_phase_rad[frame_index]))
    dip = _LEG_REACH_M * (1.0 - math.cos(leg_swing)) * vertical
    ground = np.array([*walker.ground_xy[frame_index], -dip])
    centres, axes = [], []
    for part, (pivot, semi_axes, reach) in _PLAN.items():
        limb = _rotation_x(leg_swing * _LIMB_SWING.get(part, 0.0))
        centre_body = np.asarray(pivot) + limb @ np.array([0.0, 0.0, -reach])
        centres.append(ground + body_to_world @ (centre_body * scale))
        axes.append(body_to_world @ np.diag(scale) @ limb @ np.diag(semi_axes))
    return Ellipsoids(np.array(centres), np.array(axes), np.array([int(p) for p in _PLAN], dtype=np.int8))
