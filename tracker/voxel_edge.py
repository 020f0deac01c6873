"""The voxel edge of a frame: fixed where the configuration sets it, else chosen from what the frame's
objects are, so that the voxel cue means the same at every resolution and field of view.

- An explicit `voxel_size` is used as it is, in the depth's unit.
- Relative depth ([0, 255], the paper's unit): the paper's 0.4, a few pixels wide at its scale.
- Metric depth: the edge that spans `voxel_footprint_px` pixels at the median depth of the frame's
  objects, edge = footprint * depth / fx (a pixel at depth Z is Z / fx wide). A fixed edge in metres
  is a different cue at every resolution: 0.2 m is 11 px of a person at 10 m on a 640 px wide 60 degree
  camera and 33 px at 1080p, where a flat box cloud then holds some 30 voxels and overlapping pairs
  saturate at voxel IoU 1. A frame whose objects have no valid depth keeps the previous frame's edge.
"""

from __future__ import annotations

import numpy as np

from tracker.config import TrackerConfig
from tracker.depth_units import DEFAULT_VOXEL_SIZE, DepthUnit
from tracker.geometry import Camera


def frame_voxel_edge(
    config: TrackerConfig,
    unit: DepthUnit,
    camera: Camera | None,
    object_depths: np.ndarray,
    previous: float | None,
) -> float:
    """The edge for this frame, in the depth's unit; object_depths: the mean depth of each object taking
    part (NaN where it has no valid depth); previous: the last frame's edge (None on the first)."""
    if config.voxel_size is not None:
        return config.voxel_size
    if unit == "relative255" or camera is None:
        return DEFAULT_VOXEL_SIZE[unit]
    depths = object_depths[np.isfinite(object_depths) & (object_depths > 0)]
    if not depths.size:
        return DEFAULT_VOXEL_SIZE[unit] if previous is None else previous
    return config.voxel_footprint_px * float(np.median(depths)) / camera.fx


def describe_rule(config: TrackerConfig, unit: DepthUnit | None) -> str:
    """How the edge is chosen, for people: '0.05 m (--voxel-size)', or the rule."""
    if config.voxel_size is not None:
        return f"{config.voxel_size:g} {'relative units' if unit == 'relative255' else 'm'} (voxel_size)"
    if unit == "relative255":
        return f"{DEFAULT_VOXEL_SIZE['relative255']:g} relative units (the paper's; voxel_size none)"
    footprint = config.voxel_footprint_px
    return f"{footprint:g} px at the median depth of each frame's objects (voxel_footprint_px)"
