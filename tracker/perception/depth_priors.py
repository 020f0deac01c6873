"""Geometric depth priors (`--depth box-height`, `--depth ground-plane`): depth guessed from boxes and
camera geometry. They are assumptions, NOT measurements: every pixel of a box gets one depth, so the
point cloud of a person is a flat cut-out, and the background has no depth (NaN).

- box-height: a pinhole camera sees a person of height H metres at depth z as fy * H / z pixels tall,
  so z = fy * H / box_height_px. Wrong for children, sitting people, and boxes cut by the image border
  or by occlusion (those look farther than they are).
- ground-plane: the bottom-centre of a box is taken as the person's foot on the ground plane z = 0 of a
  UCMCTrack camera file; the viewing ray through it meets the plane at the person's depth. Wrong for
  feet hidden by occluders or the image border, and on slopes and stairs.

Each box is painted over its pixel rectangle with its depth; where boxes overlap the nearer one wins.
Depth is the camera-frame z (metres), as everywhere in the tracker.
"""

from __future__ import annotations

from dataclasses import astuple
from pathlib import Path
from typing import Any

import numpy as np

from tracker.depth_units import DepthUnit
from tracker.errors import InputError
from tracker.io.sequence import FrameContext
from tracker.masks import box_pixel_bounds
from tracker.perception.base import CameraSource
from tracker.perception.box_masks import as_boxes
from tracker.perception.intrinsics import UcmcCamera, read_ucmc_camera

DEFAULT_PERSON_HEIGHT_M = 1.7


def paint_boxes(image_shape: tuple[int, int], boxes: np.ndarray, depths_m: np.ndarray) -> np.ndarray:
    """(H, W) float32 map: each box's pixel rectangle filled with its depth, nearer boxes on top,
    NaN elsewhere. Boxes with a non-finite or non-positive depth are not painted."""
    depth = np.full(image_shape, np.nan, np.float32)
    paintable = np.flatnonzero(np.isfinite(depths_m) & (depths_m > 0))
    # Far to near, so each nearer box overwrites the farther ones where they overlap.
    for index in paintable[np.argsort(-depths_m[paintable], kind="stable")]:
        row0, row1, col0, col1 = box_pixel_bounds(boxes[index], image_shape)
        depth[row0:row1, col0:col1] = depths_m[index]
    return depth


def box_height_depth(boxes: np.ndarray, focal_y_px: float, person_height_m: float) -> np.ndarray:
    """(N,) depth in metres of people of the given height whose boxes are x1, y1, x2, y2 (N, >= 4);
    NaN for boxes without height."""
    heights_px = boxes[:, 3] - boxes[:, 1]
    return np.divide(
        focal_y_px * person_height_m, heights_px, out=np.full(len(boxes), np.nan), where=heights_px > 0
    )


def ground_plane_depth(camera: UcmcCamera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Depth (camera z, metres) where the rays through pixels (u, v) meet the ground plane z = 0; NaN for
    rays at or above the horizon (they never reach the ground in front of the camera).

    The ray through (u, v) is s * ((u - cx) / fx, (v - cy) / fy, 1) in camera coordinates, whose z is s;
    in the world it is C + s R^T r, which reaches z = 0 at s = -C_z / (R^T r)_z.
    """
    k = camera.intrinsics
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, dtype=np.float64)], axis=-1)
    world_z = rays @ camera.rotation[:, 2]  # (R^T r)_z = r . (third column of R), for every ray
    height_m = camera.centre_m[2]
    return np.divide(-height_m, world_z, out=np.full(world_z.shape, np.nan), where=world_z * height_m < 0)


def ground_plane_depth_map(camera: UcmcCamera, image_shape: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 ground-plane depth at every pixel centre (NaN at and above the horizon)."""
    rows, cols = np.mgrid[0 : image_shape[0], 0 : image_shape[1]]
    return ground_plane_depth(camera, cols + 0.5, rows + 0.5).astype(np.float32)


class BoxHeightDepth:
    """Depth prior from box heights and an assumed person height.

    camera: where fy comes from (the focal length in pixels along the image's vertical axis).
    person_height_m: the assumed standing height of everyone (1.7 m).
    """

    unit: DepthUnit = "m"
    uses_detections = True

    def __init__(self, camera: CameraSource, *, person_height_m: float = DEFAULT_PERSON_HEIGHT_M) -> None:
        if not 0.0 < person_height_m < 3.0:
            raise InputError(f"assumed person height must be in (0, 3) m, got {person_height_m}")
        self.camera_source = camera
        self.person_height_m = float(person_height_m)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "box-height",
            "what": "geometric prior, not a measurement: depth = fy * person_height_m / box_height_px",
            "person_height_m": self.person_height_m,
            "camera": self.camera_source.describe(),
            "unit": self.unit,
        }

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        boxes = as_boxes(detections)
        focal_y_px = self.camera_source.camera(frame.sequence.info).fy
        return paint_boxes(
            frame.image_shape, boxes, box_height_depth(boxes, focal_y_px, self.person_height_m)
        )


class GroundPlaneDepth:
    """Depth prior from where each box's bottom-centre meets the ground plane of a UCMCTrack camera.

    camera: the parsed camera file (`UcmcCameraSource(path).ucmc`).
    paint_ground: also fill pixels outside the boxes with the ground plane's own depth (below the
        horizon; it grows without bound towards it). Off by default: only people get depth.
    """

    unit: DepthUnit = "m"
    uses_detections = True

    def __init__(self, camera: UcmcCamera, *, paint_ground: bool = False) -> None:
        self.ucmc = camera
        self.paint_ground = bool(paint_ground)
        self._ground: np.ndarray | None = None

    @classmethod
    def from_file(cls, path: Path, *, paint_ground: bool = False) -> GroundPlaneDepth:
        """The prior for a UCMCTrack camera file (InputError naming the file and line if malformed)."""
        return cls(read_ucmc_camera(path), paint_ground=paint_ground)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "ground-plane",
            "what": "geometric prior, not a measurement: box bottom-centre intersected with the ground z = 0",
            "camera_file": str(self.ucmc.source),
            "rotation": self.ucmc.rotation.tolist(),
            "translation_m": self.ucmc.translation_m.tolist(),
            "intrinsics_fx_fy_cx_cy": list(astuple(self.ucmc.intrinsics)),
            "paint_ground": self.paint_ground,
            "unit": self.unit,
        }

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        boxes = as_boxes(detections)
        foot_u = (boxes[:, 0] + boxes[:, 2]) / 2.0
        depths_m = ground_plane_depth(self.ucmc, foot_u, boxes[:, 3])
        depth = paint_boxes(frame.image_shape, boxes, depths_m)
        if self.paint_ground:
            if self._ground is None or self._ground.shape != depth.shape:
                self._ground = ground_plane_depth_map(self.ucmc, frame.image_shape)
            background = np.isnan(depth)
            depth[background] = self._ground[background]
        return depth
