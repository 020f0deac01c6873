"""What a synthetic scene holds: the camera rig over the ground plane, the figures' looks and their walks.

World frame: X right, Y forward (away from the camera, horizontally), Z up; the ground is Z = 0. The
camera stands at (0, 0, height_m) looking along +Y, pitched down by pitch_deg. Its optical frame is
OpenCV's (x right, y down, z forward), the frame the tracker's point clouds live in.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from tracker.geometry import Camera


@dataclass(frozen=True)
class CameraRig:
    """A static pinhole camera over the ground plane, square pixels, principal point at the image centre."""

    width: int
    height: int
    focal_px: float
    height_m: float
    pitch_deg: float

    @property
    def camera(self) -> Camera:
        return Camera(fx=self.focal_px, fy=self.focal_px, cx=self.width / 2.0, cy=self.height / 2.0)

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates (metres)."""
        return np.array([0.0, 0.0, self.height_m])

    @property
    def rotation(self) -> np.ndarray:
        """World-to-camera rotation R: p_camera = R (p_world - centre); rows are the camera axes in world."""
        pitch = math.radians(self.pitch_deg)
        right = [1.0, 0.0, 0.0]
        down = [0.0, -math.sin(pitch), -math.cos(pitch)]
        forward = [0.0, math.cos(pitch), -math.sin(pitch)]
        return np.array([right, down, forward])

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points (..., 3) to the camera's optical frame (..., 3)."""
        return (points_world - self.centre) @ self.rotation.T

    def to_world(self, points_camera: np.ndarray) -> np.ndarray:
        """Camera-frame points (..., 3) to world coordinates (..., 3)."""
        return points_camera @ self.rotation + self.centre

    def ground_x_at_column(self, u: float, forward_m: float, point_height_m: float = 1.0) -> float:
        """World X at which a point at depth Y = forward_m and height Z projects onto image column u.

        Scenario builders use it to place crossings in the image: two walkers whose X follow this rule at
        the same time appear at the same column however far apart they are in depth.
        """
        camera_z = self.to_camera(np.array([0.0, forward_m, point_height_m]))[2]
        return (u - self.camera.cx) * camera_z / self.focal_px


@dataclass(frozen=True)
class FigureLook:
    """Body size and colours of one person-like figure (RGB in [0, 1])."""

    height_m: float
    width_scale: float
    """Lateral/forward scale of the torso and limbs relative to an average build."""
    shirt_rgb: tuple[float, float, float]
    trousers_rgb: tuple[float, float, float]
    skin_rgb: tuple[float, float, float]
    hair_rgb: tuple[float, float, float]
    stripe_cycles: float
    """Horizontal shirt stripes over the torso's height (0: plain), so crops carry texture."""
    stripe_contrast: float


@dataclass(frozen=True)
class Walker:
    """One person: GT id, look, and per-frame ground position, heading and gait (index 0 is frame 1)."""

    person_id: int
    look: FigureLook
    ground_xy: np.ndarray
    """(T, 2) world X, Y of the figure's ground point per frame, metres."""
    heading_rad: np.ndarray
    """(T,) direction the figure faces, angle from +X towards +Y (pi/2 walks away from the camera)."""
    gait_phase_rad: np.ndarray
    """(T,) walking cycle phase; legs and arms swing with sin(phase)."""
    swing_deg: float = 14.0
    """Leg swing amplitude; arms swing at 0.6 of it in opposition (dancers swing wider)."""


@dataclass(frozen=True)
class Backdrop:
    """The static world behind the figures: a paved ground plane and a far wall; sky above has no depth."""

    wall_distance_m: float = 30.0
    wall_height_m: float = 5.5
    tile_size_m: float = 1.0
    ground_rgb: tuple[float, float, float] = (0.50, 0.48, 0.44)
    wall_rgb: tuple[float, float, float] = (0.62, 0.46, 0.38)
    sky_rgb: tuple[float, float, float] = (0.62, 0.74, 0.88)


@dataclass(frozen=True)
class Scene:
    """Everything that determines the rendered frames, except the seed-dependent noise."""

    name: str
    rig: CameraRig
    walkers: tuple[Walker, ...]
    frame_rate: float
    length: int
    backdrop: Backdrop = Backdrop()

    def fingerprint(self) -> str:
        """A digest of everything in the scene (camera, backdrop, every walker's look and motion), so a
        perception cache keyed on it never serves frames of an older layout of the same scenario."""
        digest = hashlib.sha256(
            repr((self.name, self.rig, self.backdrop, self.frame_rate, self.length)).encode()
        )
        for walker in self.walkers:
            digest.update(repr((walker.person_id, walker.look, walker.swing_deg)).encode())
            for array in (walker.ground_xy, walker.heading_rad, walker.gait_phase_rad):
                digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
        return digest.hexdigest()[:16]

    def __post_init__(self) -> None:
        ids = [w.person_id for w in self.walkers]
        if len(set(ids)) != len(ids) or min(ids, default=1) < 1:
            raise ValueError(f"walker ids must be unique and positive, got {ids}")
        for walker in self.walkers:
            if walker.ground_xy.shape != (self.length, 2):
                raise ValueError(
                    f"walker {walker.person_id}: ground_xy has shape {walker.ground_xy.shape}, "
                    f"expected ({self.length}, 2)"
                )
