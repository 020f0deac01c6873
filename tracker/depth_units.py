"""Depth units: what a depth value means, which values are valid depth, and the voxel size for each.

- "m": metric depth in metres (synthetic ground truth, metric Depth Anything checkpoints, and the
  geometric priors box-height and ground-plane). Valid: finite and > 0, the paper's D(u, v) > 0.
- "relative255": relative depth scaled linearly to [0, 255] per frame, larger = farther, as the paper
  scales Depth Anything V2. Valid: finite and >= 0. The nearest pixel of every frame is exactly 0 by
  construction, so the paper's D > 0 would drop the nearest object's nearest pixels; here 0 is the
  nearest depth, not a missing one.

The voxel edge length is in the depth's unit, because clouds are: X = (u - cx) Z / fx scales with Z.
The paper sets 0.4 in its [0, 255] units. In metres no fixed edge serves every resolution; the edge is
chosen per frame from the objects' depth (tracker.voxel_edge), and DEFAULT_VOXEL_SIZE["m"] is only the
edge of a frame before any object's depth is known.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

DepthUnit = Literal["m", "relative255"]
"""Unit of a depth map: metres (metric depth), or relative depth rescaled to [0, 255] as the paper does."""

DEPTH_UNITS: tuple[DepthUnit, ...] = ("m", "relative255")

DEFAULT_VOXEL_SIZE: dict[DepthUnit, float] = {"relative255": 0.4, "m": 0.2}
"""Voxel edge per depth unit when the configuration leaves it open: the paper's 0.4 for [0, 255] relative
depth; for metres the edge of a frame before any object's depth is known (tracker.voxel_edge)."""


def valid_depth(z: np.ndarray, unit: DepthUnit) -> np.ndarray:
    """Which depth values can be back-projected: finite and > 0 in metres, finite and >= 0 in relative255."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(z) & ((z >= 0) if unit == "relative255" else (z > 0))
