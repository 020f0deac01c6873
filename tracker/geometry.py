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


def mask_pixels(mask: InstanceMask, image_shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the mask's pixels that lie inside the image, in raster order."""
    rows, cols = np.nonzero(mask.bitmap)
    rows = rows + mask.y0
    cols = cols + mask.x0
    height, width = image_shape
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    return rows[inside], cols[inside]


def box_pixels(box: np.ndarray, image_shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the pixels whose centres fall inside an x1, y1, x2, y2 box."""
    height, width = image_shape
    col0 = max(0, math.ceil(box[0] - 0.5))
    row0 = max(0, math.ceil(box[1] - 0.5))
    col1 = min(width, math.floor(box[2] - 0.5) + 1)
    row1 = min(height, math.floor(box[3] - 0.5) + 1)
    if col1 <= col0 or row1 <= row0:
        return np.empty(0, np.intp), np.empty(0, np.intp)
    rows, cols = np.mgrid[row0:row1, col0:col1]
    return rows.ravel(), cols.ravel()


def subsample_stride(count: int, max_points: int | None) -> int:
    """The raster stride that keeps at most max_points of count points (1 keeps all); deterministic."""
    if max_points is None or count <= max_points:
        return 1
    return math.ceil(count / max_points)


def backproject(
    depth: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    camera: Camera,
    principal_point: tuple[float, float] | None = None,
    max_points: int | None = None,
) -> np.ndarray:
    """Back-project the given pixels with valid depth into camera-frame points (M, 3), float32.

    principal_point overrides the camera's (cx, cy); the paper's formula literally uses the box centre.
    Pixels are taken at their centres (u + 0.5, v + 0.5). Subsampling keeps every k-th valid pixel in
    raster order, so the same inputs always give the same cloud.
    """
    z = depth[rows, cols]
    keep = np.isfinite(z) & (z > 0)
    rows, cols, z = rows[keep], cols[keep], z[keep]
    stride = subsample_stride(z.size, max_points)
    if stride > 1:
        rows, cols, z = rows[::stride], cols[::stride], z[::stride]
    cx, cy = (camera.cx, camera.cy) if principal_point is None else principal_point
    z64 = z.astype(np.float64)
    x = (cols + 0.5 - cx) * z64 / camera.fx
    y = (rows + 0.5 - cy) * z64 / camera.fy
    return np.stack([x, y, z64], axis=1).astype(np.float32)


def mean_depth(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> float:
    """Mean of the valid depth values at the given pixels; NaN when none is valid."""
    z = depth[rows, cols]
    z = z[np.isfinite(z) & (z > 0)]
    return float(z.mean(dtype=np.float64)) if z.size else math.nan


def object_pixels(
    box: np.ndarray, mask: InstanceMask | None, image_shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """The pixels that belong to an object: its mask when given, else every pixel of its box."""
    if mask is None:
        return box_pixels(box, image_shape)
    return mask_pixels(mask, image_shape)


def measure_objects(
    depth: np.ndarray,
    camera: Camera | None,
    boxes: np.ndarray,
    masks: list[InstanceMask | None],
    *,
    build_clouds: bool,
    box_centre_principal_point: bool = False,
    max_points: int | None = None,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Mean depth (N,) of each object and, if asked, its camera-frame point cloud.

    An object's pixels are its mask (or its box when the mask is None). The mean depth uses every
    valid pixel; the cloud is subsampled to max_points by a raster stride.
    """
    if build_clouds and camera is None:
        raise ValueError("point clouds need a camera (intrinsics); none was given")
    image_shape = (int(depth.shape[0]), int(depth.shape[1]))
    depths = np.full(len(boxes), math.nan)
    clouds: list[np.ndarray] = []
    for i, (box, mask) in enumerate(zip(boxes, masks, strict=True)):
        rows, cols = object_pixels(box, mask, image_shape)
        depths[i] = mean_depth(depth, rows, cols)
        if build_clouds:
            assert camera is not None
            centre = (
                ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0) if box_centre_principal_point else None
            )
            clouds.append(backproject(depth, rows, cols, camera, centre, max_points))
    return depths, clouds
