"""How large and how far out a box may be before it cannot be a real one.

A box in a MOTChallenge file can extend past the image (people cut by the border) but not by several
image sizes, and no image is a million pixels wide. Values past these limits come from broken files or
detectors, and letting them through overflows the Kalman filter (a box's area is squared in its
covariance) into NaN results.
"""

from __future__ import annotations

import numpy as np

MAX_COORDINATE = 1e6
"""Pixels: the largest |x|, |y|, w or h any box may have, image size known or not."""
IMAGE_MARGIN = 4
"""Image sizes: a box must lie within the image grown by this many widths (heights) on each side."""


def outside_image(xyxy: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N,) mask of (N, 4) x1, y1, x2, y2 boxes that do not lie within the grown image."""
    xyxy = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    low = -IMAGE_MARGIN * np.array([width, height, width, height], dtype=np.float64)
    high = (1 + IMAGE_MARGIN) * np.array([width, height, width, height], dtype=np.float64)
    return ~np.all((xyxy >= low) & (xyxy <= high), axis=1)  # NaN compares False: outside


def image_limit(width: int, height: int) -> str:
    """The rule outside_image() applies, in words, for error messages."""
    return (
        f"a box must lie within {IMAGE_MARGIN} image sizes of the {width}x{height} image "
        f"(x {-IMAGE_MARGIN * width}..{(1 + IMAGE_MARGIN) * width}, "
        f"y {-IMAGE_MARGIN * height}..{(1 + IMAGE_MARGIN) * height})"
    )
