"""Person ReID embeddings through onnxruntime (`--reid onnx`): one L2-normalised vector per box crop.

Each box is clipped to the image, cropped, resized (bilinear) to the model's input size and normalised
by a named convention:
- "imagenet": RGB / 255, then ImageNet mean/std (torchreid models such as OSNet; 256x128 input).
- "fastreid": RGB 0-255 as is. FastReID's exported graphs (SBS-S50 at 384x128, `tools/deploy/onnx_export.py`,
  BoT-SORT / Deep OC-SORT's MOT weights) run the model's own `preprocess_image`, which subtracts
  PIXEL_MEAN and divides by PIXEL_STD (ImageNet * 255) inside the graph; FastReID's ONNX demo feeds raw
  RGB 0-255 for that reason. (Its demo resizes bicubically, BoT-SORT's adaptor bilinearly; bilinear here.)
  A graph exported without that step would need "imagenet" instead.
Crops go through the model in batches when the graph's batch dimension is dynamic (one call spread over
the cores by onnxruntime's intra-op threads), else in chunks of its fixed batch size, run side by side on
the perception worker pool with one intra-op thread each (a small graph on one crop keeps a second
intra-op thread mostly waiting). Either way a crop's embedding is the same (tested). A box with no pixel
inside the image has no appearance: its row is all zeros (cosine 0 with everything), so the tracker's
appearance cue is neutral for it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.io.sequence import FrameContext
from tracker.masks import box_pixel_bounds
from tracker.perception.base import ModelStatus
from tracker.perception.box_masks import as_boxes
from tracker.perception.onnx_models import (
    KnownWeights,
    OnnxModel,
    default_weights,
    load_onnx_model,
    resolve_input_size,
    weights_statuses,
)
from tracker.perception.workers import ordered_map, worker_count

Normalisation = Literal["imagenet", "fastreid"]

IMAGENET_MEAN_RGB = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD_RGB = np.array([0.229, 0.224, 0.225], np.float32)

DEFAULT_MODEL = "reid/osnet_x0_25_msmt17.onnx"
FASTREID_MODEL = "reid/mot17_sbs_S50.onnx"
_WHAT = "ReID"


def crop_batch(
    image_rgb: np.ndarray, boxes: np.ndarray, input_size: tuple[int, int], normalisation: Normalisation
) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3, H, W) float32 model inputs for x1, y1, x2, y2 boxes, and which boxes had pixels (K,) bool.

    A crop spans the pixels whose centres lie inside the box; boxes without any get a zero input.
    """
    height, width = input_size
    batch = np.zeros((len(boxes), height, width, 3), np.float32)
    visible = np.zeros(len(boxes), bool)
    for index, box in enumerate(boxes):
        row0, row1, col0, col1 = box_pixel_bounds(box, image_rgb.shape[:2])
        if row1 <= row0 or col1 <= col0:
            continue
        crop = image_rgb[row0:row1, col0:col1]
        batch[index] = cv2.resize(crop, (width, height), interpolation=cv2.INTER_LINEAR)
        visible[index] = True
    if normalisation == "imagenet":
        batch[visible] = (batch[visible] / 255.0 - IMAGENET_MEAN_RGB) / IMAGENET_STD_RGB
    return np.ascontiguousarray(batch.transpose(0, 3, 1, 2)), visible


def l2_normalise(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; all-zero rows stay zero."""
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, norms, out=np.zeros_like(vectors), where=norms > 0).astype(np.float32)


def _fetch_osnet(destination: Path) -> str:
    return (
        "pip install torch torchreid && download the osnet_x0_25 MSMT17 weights (.pth) from "
        'https://kaiyangzhou.github.io/deep-person-reid/MODEL_ZOO && python -c "import torch, torchreid; '
        "m = torchreid.models.build_model('osnet_x0_25', num_classes=1); "
        "torchreid.utils.load_pretrained_weights(m, 'osnet_x0_25_msmt17.pth'); m.eval(); "
        f"torch.onnx.export(m, torch.zeros(1, 3, 256, 128), '{destination}', "
        "input_names=['images'], output_names=['output'])\""
    )


def _fetch_fastreid(destination: Path) -> str:
    return (
        "git clone https://github.com/JDAI-CV/fast-reid && cd fast-reid && (get mot17_sbs_S50.pth and "
        "configs/MOT17/sbs_S50.yml from the BoT-SORT / Deep-OC-SORT README) && "
        "python tools/deploy/onnx_export.py "
        "--config-file configs/MOT17/sbs_S50.yml --name mot17_sbs_S50 "
        f"--output {destination.parent} --opts MODEL.WEIGHTS mot17_sbs_S50.pth  "
        "# then run with normalisation 'fastreid'"
    )


KNOWN_WEIGHTS = (
    KnownWeights(DEFAULT_MODEL, "OSNet x0.25 MSMT17 256x128 (default)", _fetch_osnet),
    KnownWeights(FASTREID_MODEL, "FastReID SBS-S50 MOT17 384x128", _fetch_fastreid),
)


def model_status() -> list[ModelStatus]:
    """The ReID weights `grasp-viewer models` reports: OSNet x0.25 (default) and FastReID SBS-S50."""
    return weights_statuses("--reid onnx", KNOWN_WEIGHTS)


def default_model_path() -> Path:
    """The default OSNet weights from the model directories, or InputError saying where it looked."""
    return default_weights(KNOWN_WEIGHTS[0], _WHAT)


class OnnxReidEmbedder:
    """Appearance embeddings from an ONNX person-ReID model.

    model_path: the .onnx file (default: reid/osnet_x0_25_msmt17.onnx in the model directories).
    normalisation: "imagenet" (torchreid) or "fastreid" (normalised inside the graph); see the module.
    input_size: (height, width) for graphs with a dynamic crop size (FastReID SBS: (384, 128)).
    max_batch_crops: crops per model call when the batch dimension is dynamic (bounds memory).
    threads: onnxruntime intra-op threads (default: the usable cores; one per worker for a graph of fixed
        batch size, whose chunks run on `workers` threads).
    workers: chunks of a fixed-batch graph run at once (None: worker_count(), the usable cores).
    """

    def __init__(
        self,
        model_path: Path | None = None,
        *,
        normalisation: Normalisation = "imagenet",
        input_size: tuple[int, int] | None = None,
        max_batch_crops: int = 32,
        threads: int | None = None,
        workers: int | None = None,
    ) -> None:
        if normalisation not in ("imagenet", "fastreid"):
            raise InputError(f"ReID normalisation must be 'imagenet' or 'fastreid', got {normalisation!r}")
        if max_batch_crops < 1:
            raise InputError(f"ReID max_batch_crops must be at least 1, got {max_batch_crops}")
        path = default_model_path() if model_path is None else Path(model_path)
        self.model: OnnxModel = load_onnx_model(path, what=_WHAT, threads=threads)
        self.workers = worker_count(workers) if self.model.batch_size is not None else 1
        if self.workers > 1 and threads is None:
            self.model = load_onnx_model(path, what=_WHAT, threads=1)
        self.input_size = resolve_input_size(self.model, input_size, _WHAT)
        self.normalisation: Normalisation = normalisation
        self.chunk = self.model.batch_size or max_batch_crops
        self.dimension = self._embedding_dimension()

    def _embedding_dimension(self) -> int:
        """D, from the graph's static output shape, else from one run on a blank crop; InputError for an
        output that is not one vector per crop (a detector's [1, anchors, 5 + classes], say)."""
        self._check_output_shape(self.model.output_shape)
        feature_dims = self.model.output_shape[1:]
        if feature_dims and all(d is not None for d in feature_dims):
            return int(np.prod(feature_dims))
        blank = np.zeros((self.chunk, 3, *self.input_size), np.float32)
        output = self.model.run(blank)
        self._check_output_shape(output.shape)
        return int(output.reshape(self.chunk, -1).shape[1])

    def _check_output_shape(self, shape: tuple[int | None, ...]) -> None:
        """[batch, D] or [batch, D, 1, 1]; None (dynamic) dimensions pass."""
        batch = self.model.batch_size
        wrong_batch = len(shape) > 0 and None not in (shape[0], batch) and shape[0] != batch
        extra = [d for d in shape[2:] if d is not None and d != 1]
        if len(shape) < 2 or wrong_batch or extra:
            found = ", ".join("?" if d is None else str(d) for d in shape)
            raise InputError(
                f"{self.model.path}: {_WHAT} output shape [{found}]; expected one embedding per crop, "
                "[batch, D] (is this a ReID model?)"
            )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "onnx-reid",
            "model": self.model.path.name,
            "model_sha256": self.model.sha256,
            "input_size_hw": list(self.input_size),
            "normalisation": self.normalisation,
            "resize": "bilinear",
        }

    def embed(self, frame: FrameContext, boxes: np.ndarray) -> np.ndarray:
        boxes = as_boxes(boxes)
        if boxes.shape[0] == 0:
            return np.empty((0, self.dimension), np.float32)
        if not np.isfinite(boxes).all():
            raise InputError(f"frame {frame.index}: ReID got a box with NaN or infinite coordinates")
        batch, visible = crop_batch(frame.image, boxes, self.input_size, self.normalisation)
        features = np.zeros((boxes.shape[0], self.dimension), np.float32)
        if visible.any():
            features[visible] = self._run_batches(batch[visible])
        if not np.isfinite(features).all():
            raise InputError(
                f"{self.model.path}: ReID model gave NaN or infinite features on frame {frame.index}"
            )
        return l2_normalise(features)

    def _run_batches(self, batch: np.ndarray) -> np.ndarray:
        """(K, D) raw features of (K, 3, H, W) crops, in chunks the graph accepts."""

        def run(start: int) -> np.ndarray:
            part = batch[start : start + self.chunk]
            count = part.shape[0]
            if self.model.batch_size is not None and count < self.chunk:
                # A graph with a fixed batch size gets the last chunk padded with zero crops.
                part = np.concatenate([part, np.zeros((self.chunk - count, *part.shape[1:]), np.float32)])
            return self.model.run(part).reshape(part.shape[0], -1)[:count]

        return np.concatenate(ordered_map(run, range(0, batch.shape[0], self.chunk), self.workers))
