"""The images of a recording, encoded for Rerun: the RGB frame as JPEG, the depth map as 16-bit steps of
its unit (lossless PNG-16 or raw, strided to a bounded width)."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import rerun as rr
from PIL import Image

from grasp_viewer.recording.layout import DEPTH_STORAGE_SCALE
from tracker.depth_units import DepthUnit

DepthEncoding = Literal["png", "raw"]

JPEG_QUALITY = 80
"""PIL JPEG quality of the RGB image: ~0.3 MiB for a noisy synthetic 1080p frame (q90 is ~40% more), and
artefacts too faint to matter when looking at people and boxes."""


@dataclass(frozen=True)
class DepthStorage:
    """How the depth map is stored: lossless PNG-16 (EncodedDepthImage) or raw uint16 (DepthImage, LZ4),
    on every `stride`-th pixel where stride = ceil(width / max_width), with a matching Pinhole."""

    encoding: DepthEncoding = "png"
    max_width: int = 960

    def stride(self, width: int) -> int:
        return max(1, math.ceil(width / self.max_width))


def encode_depth(
    depth: np.ndarray, unit: DepthUnit, storage: DepthStorage
) -> rr.DepthImage | rr.EncodedDepthImage:
    """The depth map as uint16 (DEPTH_STORAGE_SCALE per unit, 0 = invalid), strided, as a Rerun archetype."""
    stride = storage.stride(depth.shape[1])
    units = DEPTH_STORAGE_SCALE[unit]
    sampled = depth[::stride, ::stride]
    scaled = np.rint(sampled * np.float32(units))
    valid = np.isfinite(scaled) & (sampled > 0)
    # Valid depth never becomes 0 (= invalid) by rounding; beyond the uint16 range it saturates.
    stored = np.where(valid, np.clip(scaled, 1, 65535), 0).astype(np.uint16)
    if storage.encoding == "raw":
        return rr.DepthImage(stored, meter=units, colormap="turbo")
    # Compression level 1: ~2x faster than the default for a few percent more bytes.
    ok, png = cv2.imencode(".png", stored, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("OpenCV could not encode the depth map as PNG")
    return rr.EncodedDepthImage(png.tobytes(), media_type="image/png", meter=units, colormap="turbo")


def jpeg(image: np.ndarray, quality: int) -> bytes:
    """An RGB image as JPEG bytes at the given PIL quality."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()
