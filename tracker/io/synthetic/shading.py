"""Colours of the synthetic world: figure materials, the paved ground, the brick wall, the sky, the light.

Textures are procedural functions of surface coordinates (ellipsoid-local for figures, metres on the
ground and wall), so they move with the surface and give ReID, GrabCut and the eye something to hold on
to. All colours are linear RGB floats in [0, 1].
"""

from __future__ import annotations

import numpy as np

from tracker.io.synthetic.body import Part
from tracker.io.synthetic.scene import Backdrop, FigureLook

SUN_DIRECTION_WORLD = np.array([-0.45, -0.55, 0.70]) / np.linalg.norm([-0.45, -0.55, 0.70])
"""Unit vector towards the light: high, from the camera's left and behind it, so fronts are lit."""
AMBIENT = 0.38
DIFFUSE = 0.62


def hash01(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """A fixed pseudo-random value in [0, 1) per integer cell (i, j), for per-tile and per-brick variation."""
    value = np.sin(i * 12.9898 + j * 78.233) * 43758.5453
    return value - np.floor(value)


def lambert(normals: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Ambient plus diffuse brightness (n,) of unit normals (n, 3) under a unit light direction (3,)."""
    return AMBIENT + DIFFUSE * np.clip(normals @ light, 0.0, None)


def figure_albedo(part: Part, local: np.ndarray, look: FigureLook) -> np.ndarray:
    """Albedo (n, 3) of points on one body part, given their unit-sphere coordinates (n, 3).

    Local axes are the figure's (x its right, y forward, z up), so hair sits on top and at the back,
    hands and shoes at the ends of the limbs, stripes run around the torso.
    """
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    count = local.shape[0]
    # A faint weave so that flat-coloured cloth is not perfectly flat.
    weave = 1.0 + 0.06 * np.sin(47.0 * x + 31.0 * y + 53.0 * z)
    if part == Part.HEAD:
        hair = (z > 0.3) | ((y < -0.25) & (z > -0.45))
        colour = np.where(hair[:, None], look.hair_rgb, look.skin_rgb)
        return colour * weave[:, None]
    if part == Part.TORSO:
        stripes = np.sin(np.pi * look.stripe_cycles * z) > 0.0
        shade = np.where(stripes, 1.0 - look.stripe_contrast, 1.0)
        return np.asarray(look.shirt_rgb) * (shade * weave)[:, None]
    if part in (Part.LEFT_ARM, Part.RIGHT_ARM):
        hand = z < -0.7
        colour = np.where(hand[:, None], look.skin_rgb, look.shirt_rgb)
        return colour * weave[:, None]
    shoe = (z < -0.86) if part in (Part.LEFT_LEG, Part.RIGHT_LEG) else np.zeros(count, bool)
    colour = np.where(shoe[:, None], (0.08, 0.07, 0.07), look.trousers_rgb)
    return colour * weave[:, None]


def ground_colour(x_m: np.ndarray, y_m: np.ndarray, backdrop: Backdrop) -> np.ndarray:
    """Paving tiles (n, 3): per-tile brightness variation and darker grout lines."""
    size = backdrop.tile_size_m
    u, v = x_m / size, y_m / size
    tile = hash01(np.floor(u), np.floor(v))
    grout = ((u - np.floor(u)) < 0.04) | ((v - np.floor(v)) < 0.04)
    brightness = np.where(grout, 0.62, 0.84 + 0.32 * tile)
    speckle = 1.0 + 0.05 * np.sin(91.0 * x_m) * np.sin(77.0 * y_m)
    return np.asarray(backdrop.ground_rgb) * (brightness * speckle)[:, None]


def wall_colour(x_m: np.ndarray, z_m: np.ndarray, backdrop: Backdrop) -> np.ndarray:
    """Brick wall (n, 3) with rows of dark windows: half-brick offset every other course."""
    course = np.floor(z_m / 0.25)
    brick_u = x_m / 0.5 + 0.5 * (course % 2)
    brick = hash01(np.floor(brick_u), course)
    mortar = ((brick_u - np.floor(brick_u)) < 0.06) | ((z_m / 0.25 - course) < 0.1)
    brightness = np.where(mortar, 0.70, 0.80 + 0.35 * brick)
    colour = np.asarray(backdrop.wall_rgb) * brightness[:, None]
    window_u, window_v = x_m / 3.0 - np.floor(x_m / 3.0), z_m / 2.5 - np.floor(z_m / 2.5)
    window = (z_m > 1.2) & (window_u > 0.3) & (window_u < 0.7) & (window_v > 0.25) & (window_v < 0.8)
    return np.where(window[:, None], (0.16, 0.19, 0.24), colour)


def sky_colour(rows: np.ndarray, image_height: int, backdrop: Backdrop) -> np.ndarray:
    """A vertical gradient (n, 3), deeper blue towards the top of the image."""
    fade = (rows / max(image_height - 1, 1))[:, None]
    return np.asarray(backdrop.sky_rgb) * (0.85 + 0.25 * fade)


def fog(colour: np.ndarray, distance_m: np.ndarray, backdrop: Backdrop) -> np.ndarray:
    """Aerial perspective: far surfaces fade towards the sky colour."""
    amount = (1.0 - np.exp(-distance_m / 120.0))[:, None]
    return colour * (1.0 - amount) + np.asarray(backdrop.sky_rgb) * amount
