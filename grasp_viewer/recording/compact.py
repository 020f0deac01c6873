"""What the default (`compact`) recording keeps of a frame's big data, so that a 1080p sequence fits a
laptop (issue 24): the masks at the viewer's display width (every stride-th pixel, drawn at full size
through a scale transform; the reader blows them back up, as it does the depth map), and each track's
cloud decimated for display: every k-th point, at most TRACK_POINTS a track and FRAME_POINTS a frame.
The tracker, its voxels and every cue were computed on the whole cloud; only the picture is thinner.
`full` keeps every mask pixel and every point.
"""

from __future__ import annotations

import math

import numpy as np

DISPLAY_WIDTH = 960
"""Masks wider than this are stored on every ceil(width / DISPLAY_WIDTH)-th pixel (2 at 1080p)."""
TRACK_POINTS = 1000
"""A track's display cloud holds at most this many points."""
FRAME_POINTS = 20_000
"""All tracks' display clouds of a frame hold at most about this many points (dense crowds)."""


def mask_stride(width: int) -> int:
    """The pixel stride of a compact recording's masks for images `width` pixels wide."""
    return max(1, math.ceil(width / DISPLAY_WIDTH))


def points_per_track(tracks: int) -> int:
    """The display cloud size of each of a frame's `tracks` tracks."""
    return max(1, min(TRACK_POINTS, FRAME_POINTS // max(tracks, 1)))


def display_cloud(cloud: np.ndarray, points: int) -> np.ndarray:
    """Every k-th point of an (n, 3) cloud, the smallest k that keeps at most `points` of them."""
    step = max(1, math.ceil(cloud.shape[0] / points))
    return cloud[::step]
