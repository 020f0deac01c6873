"""Pure geometry and colour for the recording and the report: no Rerun.

Track colours, the Kalman filter's uncertainty as camera-frame ellipsoids, the intrinsics of a strided
(subsampled) image, and the segmentation image painted from instance masks.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from tracker.geometry import Camera
from tracker.masks import InstanceMask

COVARIANCE_SIGMAS = 2.0
"""Half-axes of the covariance ellipsoid in standard deviations (2-sigma: ~74% of a 3-D Gaussian)."""


def track_colors(ids: np.ndarray) -> np.ndarray:
    """Stable, well separated RGB colours (N, 3) uint8: golden-ratio hue steps per id."""
    hue = (np.asarray(ids, dtype=np.float64) * 0.6180339887498949) % 1.0
    hsv = np.stack([hue * 180.0, np.full_like(hue, 190.0), np.full_like(hue, 240.0)], axis=-1)
    return cv2.cvtColor(hsv.astype(np.uint8)[None], cv2.COLOR_HSV2RGB)[0]


def camera_ellipsoids(
    states: np.ndarray, covariances: np.ndarray, camera: Camera, sigmas: float = COVARIANCE_SIGMAS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The KF's (x, y, d) uncertainty as camera-frame ellipsoids: centres, half-axes, xyzw rotations.

    x, y are the box centre in pixels and d the depth, so the centre is the back-projection
    X = (x - cx) d / fx, Y = (y - cy) d / fy, Z = d, and the covariance is carried to camera space to
    first order with the Jacobian of that map at the state: J = [[d/fx, 0, (x-cx)/fx],
    [0, d/fy, (y-cy)/fy], [0, 0, 1]], Sigma_cam = J Sigma_xyd J^T. Its eigenvectors give the rotation,
    sigmas * sqrt(eigenvalues) the half-axes. Needs the 9-d state [x, y, s, r, d, ...].
    """
    from scipy.spatial.transform import Rotation  # 0.2 s to import: only when a recording logs ellipsoids

    x, y, d = states[:, 0], states[:, 1], states[:, 4]
    picked = [0, 1, 4]
    sigma_xyd = covariances[:, picked][:, :, picked]
    jacobian = np.zeros((states.shape[0], 3, 3))
    jacobian[:, 0, 0] = d / camera.fx
    jacobian[:, 0, 2] = (x - camera.cx) / camera.fx
    jacobian[:, 1, 1] = d / camera.fy
    jacobian[:, 1, 2] = (y - camera.cy) / camera.fy
    jacobian[:, 2, 2] = 1.0
    sigma_cam = jacobian @ sigma_xyd @ jacobian.transpose(0, 2, 1)
    eigenvalues, eigenvectors = np.linalg.eigh(sigma_cam)
    # eigh may return a reflection; flip one axis so every basis is a proper rotation.
    eigenvectors[:, :, 2] *= np.sign(np.linalg.det(eigenvectors))[:, None]
    centres = np.stack([(x - camera.cx) * d / camera.fx, (y - camera.cy) * d / camera.fy, d], axis=1)
    half_sizes = sigmas * np.sqrt(np.maximum(eigenvalues, 0.0))
    return centres, half_sizes, Rotation.from_matrix(eigenvectors).as_quat()


def strided_camera(camera: Camera, stride: int) -> Camera:
    """Intrinsics of the image made of every stride-th pixel (pixel r shows full-res pixel stride * r).

    A stored pixel's centre u_s + 0.5 shows full-res u = stride * u_s + 0.5, so
    fx_s = fx / stride and cx_s = (cx + stride / 2 - 0.5) / stride (same for y).
    """
    return Camera(
        fx=camera.fx / stride,
        fy=camera.fy / stride,
        cx=(camera.cx + stride / 2 - 0.5) / stride,
        cy=(camera.cy + stride / 2 - 0.5) / stride,
    )


def paint_masks(
    masks: Sequence[InstanceMask], ids: np.ndarray, depths: np.ndarray, shape: tuple[int, int]
) -> np.ndarray:
    """Segmentation image (H, W) uint16: each mask's pixels get its id, far masks painted first."""
    height, width = shape
    image = np.zeros(shape, np.uint16)
    # NaN depth (unknown) is painted first, so any object with a known depth lies above it.
    order = np.argsort(-np.nan_to_num(depths, nan=np.inf), kind="stable")
    for row in order:
        mask = masks[row]
        h, w = mask.bitmap.shape
        r0, c0 = max(mask.y0, 0), max(mask.x0, 0)
        r1, c1 = min(mask.y0 + h, height), min(mask.x0 + w, width)
        if r1 > r0 and c1 > c0:
            crop = mask.bitmap[r0 - mask.y0 : r1 - mask.y0, c0 - mask.x0 : c1 - mask.x0]
            image[r0:r1, c0:c1][crop] = ids[row]
    return image
