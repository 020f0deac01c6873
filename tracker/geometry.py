"""Pinhole camera and the back-projection of depth pixels into per-object point clouds.

Clouds are in the camera's optical frame (x right, y down, z forward, OpenCV/RDF), in the unit of the
depth map (metres for metric depth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracker.frame import InstanceMask


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in pixels: focal lengths and principal point."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"camera intrinsics must be finite with positive focal lengths, got {values}")

    @classmethod
    def from_fov(cls, width: int, height: int, horizontal_fov_deg: float = 60.0) -> Camera:
        """Square pixels, principal point at the image centre, focal length from a horizontal FOV."""
        if not 1.0 < horizontal_fov_deg < 179.0:
            raise ValueError(
                f"horizontal field of view must be in (1, 179) degrees, got {horizontal_fov_deg}"
            )
        focal = (width / 2.0) / math.tan(math.radians(horizontal_fov_deg) / 2.0)
        return cls(fx=focal, fy=focal, cx=width / 2.0, cy=height / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) to pixel coordinates (N, 2)."""
        z = points[:, 2]
        return np.stack([self.fx * points[:, 0] / z + self.cx, self.fy * points[:, 1] / z + self.cy], axis=1)


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """Pixels whose depth can be back-projected: finite and strictly positive."""
    return np.isfinite(depth) & (depth > 0)


def sampling_step(pixels: int, max_points: int | None) -> int:
    """Row and column step of the regular grid that samples about max_points of `pixels` (1 keeps all)."""
    if max_points is None or pixels <= max_points:
        return 1
    return math.ceil(math.sqrt(pixels / max_points))


def mask_pixels(
    mask: InstanceMask, image_shape: tuple[int, int], max_points: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the mask's pixels inside the image, in raster order.

    With max_points, a large mask is sampled on a regular grid (every k-th row and column of its crop),
    so the work is proportional to the sample, not to the mask.
    """
    step = sampling_step(mask.area, max_points)
    rows, cols = np.nonzero(mask.bitmap[::step, ::step])
    rows = rows * step + mask.y0
    cols = cols * step + mask.x0
    height, width = image_shape
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    return rows[inside], cols[inside]


def box_pixels(
    box: np.ndarray, image_shape: tuple[int, int], max_points: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the pixels whose centres fall inside an x1, y1, x2, y2 box (sampled on
    a regular grid when max_points is given and the box is larger)."""
    height, width = image_shape
    col0 = max(0, math.ceil(box[0] - 0.5))
    row0 = max(0, math.ceil(box[1] - 0.5))
    col1 = min(width, math.floor(box[2] - 0.5) + 1)
    row1 = min(height, math.floor(box[3] - 0.5) + 1)
    if col1 <= col0 or row1 <= row0:
        return np.empty(0, np.intp), np.empty(0, np.intp)
    step = sampling_step((row1 - row0) * (col1 - col0), max_points)
    rows, cols = np.mgrid[row0:row1:step, col0:col1:step]
    return rows.ravel(), cols.ravel()


def pixels_to_points(
    rows: np.ndarray,
    cols: np.ndarray,
    z: np.ndarray,
    camera: Camera,
    cx: float | np.ndarray,
    cy: float | np.ndarray,
) -> np.ndarray:
    """Back-project pixel centres (col + 0.5, row + 0.5) at depth z to camera-frame points (M, 3) float32."""
    z64 = z.astype(np.float64)
    points = np.empty((z.size, 3), np.float32)
    points[:, 0] = (cols + 0.5 - cx) * z64 / camera.fx
    points[:, 1] = (rows + 0.5 - cy) * z64 / camera.fy
    points[:, 2] = z64
    return points


def backproject(
    depth: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    camera: Camera,
    principal_point: tuple[float, float] | None = None,
) -> np.ndarray:
    """Back-project the given pixels with valid depth into camera-frame points (M, 3), float32.

    principal_point overrides the camera's (cx, cy); the paper's formula literally uses the box centre.
    """
    z = depth[rows, cols]
    keep = np.isfinite(z) & (z > 0)
    cx, cy = (camera.cx, camera.cy) if principal_point is None else principal_point
    return pixels_to_points(rows[keep], cols[keep], z[keep], camera, cx, cy)


def mean_depth(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> float:
    """Mean of the valid depth values at the given pixels; NaN when none is valid."""
    z = depth[rows, cols]
    z = z[np.isfinite(z) & (z > 0)]
    return float(z.mean(dtype=np.float64)) if z.size else math.nan
