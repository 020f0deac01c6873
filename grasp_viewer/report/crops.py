"""The report's pictures: a crop of a frame around the boxes of a switch, with one run's masks blended in and
its detections boxed and labelled with that run's track ids; the depth under it colour-mapped; both
as embedded JPEG data URIs."""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Iterable

import cv2
import numpy as np
from PIL import Image

from grasp_viewer.recording.frame_view import FrameView
from grasp_viewer.recording.layout import UNMATCHED_DETECTION_ID
from grasp_viewer.recording.scene_geometry import track_colors

CROP_HEIGHT = 220
"""Height in pixels of every embedded crop (crops are scaled to it, so small people stay visible)."""
CROP_PADDING = 0.35
"""Context around the boxes involved, as a fraction of their union's size."""
MASK_OPACITY = 0.45
JPEG_QUALITY = 85


def data_uri(image: np.ndarray) -> str:
    """An image as an embedded JPEG data URI."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=JPEG_QUALITY)
    return "data:image/jpeg;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def id_colours(ids: np.ndarray) -> np.ndarray:
    """(H, W, 3) float colours of a track-id image: each id's track colour, unmatched grey."""
    unique, inverse = np.unique(ids, return_inverse=True)
    palette = track_colors(unique).astype(np.float32)
    palette[unique == UNMATCHED_DETECTION_ID] = 160.0
    return palette[inverse.reshape(ids.shape)]


def crop_region(boxes: Iterable[np.ndarray], shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """x0, y0, x1, y1 (pixels, within the image) around the union of the boxes, with context."""
    stacked = np.array([np.asarray(b, np.float64)[:4] for b in boxes]).reshape(-1, 4)
    if stacked.shape[0] == 0:
        return None
    x0, y0 = stacked[:, :2].min(axis=0)
    x1, y1 = stacked[:, 2:].max(axis=0)
    pad_x, pad_y = CROP_PADDING * max(x1 - x0, 32.0), CROP_PADDING * max(y1 - y0, 32.0)
    height, width = shape
    region = (
        int(max(0, math.floor(x0 - pad_x))),
        int(max(0, math.floor(y0 - pad_y))),
        int(min(width, math.ceil(x1 + pad_x))),
        int(min(height, math.ceil(y1 + pad_y))),
    )
    return region if region[2] > region[0] and region[3] > region[1] else None


def render_crop(view: FrameView, region: tuple[int, int, int, int], highlight_row: int = -1) -> np.ndarray:
    """The region of the image with the run's masks blended in and its detection boxes labelled with
    the run's track ids (the highlighted detection drawn thicker, in white), scaled to CROP_HEIGHT."""
    assert view.rgb is not None
    x0, y0, x1, y1 = region
    crop = view.rgb[y0:y1, x0:x1].astype(np.float32)
    if view.masks is not None:
        ids = view.masks[y0:y1, x0:x1]
        on = ids > 0
        crop[on] = (1.0 - MASK_OPACITY) * crop[on] + MASK_OPACITY * id_colours(ids)[on]
    scale = CROP_HEIGHT / (y1 - y0)
    size = (max(1, round((x1 - x0) * scale)), CROP_HEIGHT)
    out = cv2.resize(np.clip(crop, 0, 255).astype(np.uint8), size, interpolation=cv2.INTER_LINEAR)
    colours = track_colors(np.maximum(view.track_ids, 0))
    for row, (box, track_id) in enumerate(zip(view.boxes, view.track_ids, strict=True)):
        if box[2] < x0 or box[0] > x1 or box[3] < y0 or box[1] > y1:
            continue
        a = (round((box[0] - x0) * scale), round((box[1] - y0) * scale))
        b = (round((box[2] - x0) * scale), round((box[3] - y0) * scale))
        colour = (255, 255, 255) if row == highlight_row else tuple(int(c) for c in colours[row])
        if track_id < 0:
            colour = (160, 160, 160)
        cv2.rectangle(out, a, b, colour, 3 if row == highlight_row else 1, cv2.LINE_AA)
        label = str(int(track_id)) if track_id >= 0 else "-"
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
        top = max(a[1], th + 4)
        cv2.rectangle(out, (a[0], top - th - 4), (a[0] + tw + 4, top), colour, -1)
        cv2.putText(out, label, (a[0] + 2, top - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def render_depth(depth: np.ndarray, region: tuple[int, int, int, int]) -> tuple[np.ndarray, float, float]:
    """The region of the depth map colour-mapped (turbo, near = blue) over its own 2-98% range, invalid
    pixels black; with that range's ends."""
    x0, y0, x1, y1 = region
    crop = depth[y0:y1, x0:x1]
    valid = np.isfinite(crop) & (crop > 0)
    if not valid.any():
        return np.zeros((CROP_HEIGHT, max(1, round((x1 - x0) * CROP_HEIGHT / (y1 - y0))), 3), np.uint8), 0, 0
    low, high = np.percentile(crop[valid], [2.0, 98.0])
    scaled = np.clip((np.where(valid, crop, low) - low) / max(high - low, 1e-6), 0.0, 1.0)
    coloured = cv2.applyColorMap(np.round(255 * scaled).astype(np.uint8), cv2.COLORMAP_TURBO)
    coloured = cv2.cvtColor(coloured, cv2.COLOR_BGR2RGB)
    coloured[~valid] = 0
    scale = CROP_HEIGHT / (y1 - y0)
    size = (max(1, round((x1 - x0) * scale)), CROP_HEIGHT)
    return cv2.resize(coloured, size, interpolation=cv2.INTER_NEAREST), float(low), float(high)
