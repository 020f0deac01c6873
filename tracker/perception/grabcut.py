"""GrabCut masks initialised from the box (`--masks grabcut`): a model-free box-prompted segmenter.

For each box, OpenCV's GrabCut runs on a crop around it (the box plus a margin on every side, clipped to
the image): pixels outside the box are background by construction, pixels inside are "probably
foreground", a torso strip at the box's centre (columns 40-60 %, rows 15-60 % of the box) is foreground
by construction, and a few iterations of colour-model fitting and graph cuts separate the person from
the background inside the box. The mask never leaves the box.

- The torso seed is what makes GrabCut usable on pedestrians: started from the rectangle alone, on
  TUD-Campus and TUD-Stadtmitte (FRCNN boxes, every 10th frame) it returned a nearly empty mask or no
  foreground at all (then the box) for most boxes: median fill 0.01 / 0.03 of the box, and the masks of
  a box and the same box moved by ~3 px overlapped by a median IoU of 0.0. Seeded, the median fill is
  0.28 / 0.48 and that overlap 0.71 / 0.78, so a detection's mask and a track's mask of the same person
  agree, which is what voxel IoU compares.

- Speed: crops whose longer side exceeds `max_side_px` (128) are downscaled (area interpolation) before
  GrabCut and the mask is scaled back (nearest). GrabCut's cost grows faster than the pixel count: on
  the TUD boxes above, seeded, 15-24 ms per box at 128 px and 57-115 ms at 256 px, for a shifted-box
  IoU 0.78 -> 0.84; a synthetic figure's mask IoU with the truth stays about 0.95 from 160 down to 120 px
  (1.0 at full size: the loss is the blurred boundary of the downscaled crop).
- Robustness: a box narrower or shorter than `min_box_side_px`, a crop with too few background pixels
  (a box filling the whole image) or a GrabCut result with no foreground gives the box itself as the mask
  (what `--masks box` would give), never an error. A box with no pixel inside the image gives an empty mask.
- Deterministic: OpenCV's RNG (used by GrabCut's k-means initialisation) is reseeded before every box,
  so a box's mask does not depend on the other boxes or on the call order.
- Every core: a frame's boxes are segmented on the perception worker pool (`workers`, default the usable
  cores, `GRASP_WORKERS` overrides); OpenCV's RNG is per thread, so the masks are those of one worker.
  OpenCV's own threads are turned off: the pool fills the cores.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask, box_pixel_bounds
from tracker.perception.box_masks import as_boxes
from tracker.perception.workers import ordered_map

# GrabCut fits 5-component colour GMMs; with fewer background samples than this the fit is meaningless.
MIN_BACKGROUND_PX = 64
TORSO_COLUMNS = (0.4, 0.6)
TORSO_ROWS = (0.15, 0.6)
"""The certain-foreground seed, as fractions of the box: a standing person's torso is there."""


class GrabCutSegmenter:
    """Box-prompted masks from GrabCut.

    iterations: GrabCut iterations per box (3).
    margin_fraction: background margin around the box on each side, as a fraction of the box's width
        (left/right) and height (top/bottom) (0.2).
    min_margin_px: the margin is at least this many pixels (8), so thin boxes still see background.
    max_side_px: crops longer than this are downscaled to it before GrabCut (128; None: never).
    min_box_side_px: boxes with a side shorter than this get the box as their mask (8).
    seed: OpenCV RNG seed set before each box (0).
    torso_seed: mark the torso strip (TORSO_COLUMNS x TORSO_ROWS of the box) as certain foreground (True;
        False starts from the rectangle alone, OpenCV's plain GC_INIT_WITH_RECT).
    workers: threads segmenting a frame's boxes at once (None: worker_count(), the usable cores); the
        masks do not depend on it.
    """

    def __init__(
        self,
        *,
        iterations: int = 3,
        margin_fraction: float = 0.2,
        min_margin_px: int = 8,
        max_side_px: int | None = 128,
        min_box_side_px: int = 8,
        seed: int = 0,
        torso_seed: bool = True,
        workers: int | None = None,
    ) -> None:
        if iterations < 1 or margin_fraction < 0 or min_margin_px < 1 or min_box_side_px < 1:
            raise InputError("GrabCut needs iterations >= 1, margins >= 0 / >= 1 px, min box side >= 1 px")
        if max_side_px is not None and max_side_px < 16:
            raise InputError(f"GrabCut max_side_px must be at least 16, got {max_side_px}")
        self.iterations = iterations
        self.margin_fraction = margin_fraction
        self.min_margin_px = min_margin_px
        self.max_side_px = max_side_px
        self.min_box_side_px = min_box_side_px
        self.seed = seed
        self.torso_seed = torso_seed
        self.workers = workers
        # Several GrabCuts run at once (the worker pool, the perception-ahead threads): OpenCV's own
        # threads inside each (k-means' parallel loops) would oversubscribe the cores. Measured on 2
        # cores, 40 TUD-Stadtmitte frames on 2 workers: 3.56 s with them, 3.03 s without; the masks are
        # the same either way. The setting is OpenCV's, for the whole process.
        cv2.setNumThreads(1)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "grabcut",
            "iterations": self.iterations,
            "margin_fraction": self.margin_fraction,
            "min_margin_px": self.min_margin_px,
            "max_side_px": self.max_side_px,
            "min_box_side_px": self.min_box_side_px,
            "seed": self.seed,
            "torso_seed": (
                {"columns": list(TORSO_COLUMNS), "rows": list(TORSO_ROWS)} if self.torso_seed else None
            ),
            "fallback": "the box itself (tiny box, no background around it, or empty result)",
        }

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        boxes = as_boxes(boxes)
        if boxes.shape[0] == 0:
            return []
        image = frame.image
        return ordered_map(lambda box: self._segment_box(image, box), boxes, self.workers)

    def _segment_box(self, image: np.ndarray, box: np.ndarray) -> InstanceMask:
        shape = (int(image.shape[0]), int(image.shape[1]))
        row0, row1, col0, col1 = box_pixel_bounds(box, shape)
        if row1 <= row0 or col1 <= col0:
            return InstanceMask.empty()
        box_mask = InstanceMask(col0, row0, np.ones((row1 - row0, col1 - col0), bool))
        if min(row1 - row0, col1 - col0) < self.min_box_side_px:
            return box_mask
        margin_x = max(self.min_margin_px, math.ceil(self.margin_fraction * (col1 - col0)))
        margin_y = max(self.min_margin_px, math.ceil(self.margin_fraction * (row1 - row0)))
        crop_row0, crop_row1 = max(0, row0 - margin_y), min(shape[0], row1 + margin_y)
        crop_col0, crop_col1 = max(0, col0 - margin_x), min(shape[1], col1 + margin_x)
        crop_height, crop_width = crop_row1 - crop_row0, crop_col1 - crop_col0
        if crop_height * crop_width - (row1 - row0) * (col1 - col0) < MIN_BACKGROUND_PX:
            return box_mask

        crop = np.ascontiguousarray(image[crop_row0:crop_row1, crop_col0:crop_col1])
        scale = 1.0
        if self.max_side_px is not None and max(crop_height, crop_width) > self.max_side_px:
            scale = self.max_side_px / max(crop_height, crop_width)
            small_size = (max(1, round(crop_width * scale)), max(1, round(crop_height * scale)))
            crop = cv2.resize(crop, small_size, interpolation=cv2.INTER_AREA)
        # The box inside the (possibly scaled) crop, at least one pixel and inside the crop.
        x0 = min(math.floor((col0 - crop_col0) * scale), crop.shape[1] - 1)
        y0 = min(math.floor((row0 - crop_row0) * scale), crop.shape[0] - 1)
        x1 = max(x0 + 1, min(math.ceil((col1 - crop_col0) * scale), crop.shape[1]))
        y1 = max(y0 + 1, min(math.ceil((row1 - crop_row0) * scale), crop.shape[0]))

        labels = np.zeros(crop.shape[:2], np.uint8)
        background_model = np.zeros((1, 65), np.float64)
        foreground_model = np.zeros((1, 65), np.float64)
        cv2.setRNGSeed(self.seed)
        if self.torso_seed:
            labels[:] = cv2.GC_BGD
            labels[y0:y1, x0:x1] = cv2.GC_PR_FGD
            width, height = x1 - x0, y1 - y0
            left, right = (x0 + int(f * width) for f in TORSO_COLUMNS)
            top, bottom = (y0 + int(f * height) for f in TORSO_ROWS)
            labels[top : max(bottom, top + 1), left : max(right, left + 1)] = cv2.GC_FGD
            rect, mode = None, cv2.GC_INIT_WITH_MASK
        else:
            rect, mode = (x0, y0, x1 - x0, y1 - y0), cv2.GC_INIT_WITH_RECT
        cv2.grabCut(crop, labels, rect, background_model, foreground_model, self.iterations, mode)
        foreground = ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).astype(np.uint8)
        if scale != 1.0:
            foreground = cv2.resize(foreground, (crop_width, crop_height), interpolation=cv2.INTER_NEAREST)
        inside_box = foreground[row0 - crop_row0 : row1 - crop_row0, col0 - crop_col0 : col1 - crop_col0]
        if not inside_box.any():
            return box_mask
        return InstanceMask(col0, row0, inside_box.astype(bool))
