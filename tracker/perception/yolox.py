"""YOLOX person detector through onnxruntime (`--detector yolox`).

Works with any YOLOX ONNX export whose output is [1, A, 5 + C] (A anchors over strides 8/16/32,
x, y, w, h, objectness, C class scores; objectness and classes already through a sigmoid, as every YOLOX
export is): the bundled COCO YOLOX-nano 416x416 and e.g. ByteTrack's one-class YOLOX-X at 800x1440.
The input size is read from the model; non-square sizes are fine.

Preprocessing, named:
- "yolox": YOLOX >= 0.2 (`ValTransform(legacy=False)`): BGR 0-255 float32, no normalisation.
- "bytetrack": the legacy YOLOX that ByteTrack / OC-SORT ship their MOT detectors with: RGB / 255 then
  ImageNet mean/std, applied after padding.
Both letterbox the same way: keep the aspect ratio, resize to (int(w * r), int(h * r)) with bilinear
interpolation, put the image at the top-left, pad with 114.

Post-processing follows YOLOX's demo: decode the grid ((x + grid) * stride, exp(wh) * stride; skipped for
graphs exported with decoding inside, which "auto" recognises from the output values), score =
objectness * best class score, keep anchors whose best class is person (class 0) with score >=
`score_threshold`, greedy NMS at `nms_iou_threshold` (suppress IoU > threshold), map back by the letterbox
scale and clip to the image.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.io.mot import SequenceInfo
from tracker.io.sequence import FrameContext
from tracker.perception.base import ModelStatus
from tracker.perception.onnx_models import (
    KnownWeights,
    OnnxModel,
    default_weights,
    load_onnx_model,
    resolve_input_size,
    weights_statuses,
)

Preprocessing = Literal["yolox", "bytetrack"]
OutputFormat = Literal["auto", "raw", "decoded"]

STRIDES = (8, 16, 32)
PAD_VALUE = 114
PERSON_CLASS = 0
IMAGENET_MEAN_RGB = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD_RGB = np.array([0.229, 0.224, 0.225], np.float32)
# exp() of a raw log-size beyond this is a box larger than any image; clipping avoids float overflow.
MAX_LOG_SIZE = 20.0

DEFAULT_MODEL = "detector/yolox_nano_416x416.onnx"
BYTETRACK_MODEL = "detector/bytetrack_x_mot17.onnx"
_WHAT = "YOLOX detector"


def letterbox(
    image_rgb: np.ndarray, input_size: tuple[int, int], preprocessing: Preprocessing = "yolox"
) -> tuple[np.ndarray, float]:
    """The (1, 3, H, W) float32 network input for an RGB uint8 image, and the resize scale r."""
    height, width = input_size
    image_height, image_width = image_rgb.shape[:2]
    scale = min(height / image_height, width / image_width)
    resized_width, resized_height = int(image_width * scale), int(image_height * scale)
    resized = cv2.resize(image_rgb, (resized_width, resized_height), interpolation=cv2.INTER_LINEAR)
    canvas = np.full((height, width, 3), PAD_VALUE, np.float32)
    # Resizing acts on each channel alone, so swapping to BGR ("yolox") after it gives the same values.
    canvas[:resized_height, :resized_width] = resized[:, :, ::-1] if preprocessing == "yolox" else resized
    if preprocessing == "bytetrack":
        canvas = (canvas / 255.0 - IMAGENET_MEAN_RGB) / IMAGENET_STD_RGB
    return np.ascontiguousarray(canvas.transpose(2, 0, 1)[None], dtype=np.float32), scale


@lru_cache(maxsize=8)
def anchor_grid(input_size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Grid cell (x, y) (A, 2) and stride (A, 1) of every anchor, in YOLOX's output order: stride 8 first,
    then 16, 32; row-major within a stride (x fastest)."""
    height, width = input_size
    cells, strides = [], []
    for stride in STRIDES:
        ys, xs = np.mgrid[0 : height // stride, 0 : width // stride]
        cells.append(np.stack([xs.ravel(), ys.ravel()], axis=1))
        strides.append(np.full((xs.size, 1), stride))
    grid = np.concatenate(cells).astype(np.float32)
    stride_column = np.concatenate(strides).astype(np.float32)
    grid.flags.writeable = False
    stride_column.flags.writeable = False
    return grid, stride_column


def looks_decoded(predictions: np.ndarray, grid: np.ndarray, strides: np.ndarray) -> bool:
    """True when the x, y columns are already pixel centres (decoding inside the graph).

    Raw outputs are small offsets from each anchor's cell; decoded ones are (cell + offset) * stride.
    Whichever hypothesis leaves the smaller median offset wins; on real outputs the two differ by an
    order of magnitude (about 0.5 cells against a quarter of the grid width).
    """
    xy = predictions[:, :2]
    raw_offset = float(np.median(np.abs(xy)))
    decoded_offset = float(np.median(np.abs(xy / strides - grid)))
    return decoded_offset < raw_offset


def decode_boxes(predictions: np.ndarray, grid: np.ndarray, strides: np.ndarray) -> np.ndarray:
    """Raw grid predictions (A, >= 4) to centre x, centre y, width, height (A, 4) in input pixels."""
    xy = (predictions[:, :2] + grid) * strides
    wh = np.exp(np.minimum(predictions[:, 2:4], MAX_LOG_SIZE)) * strides
    return np.concatenate([xy, wh], axis=1)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Greedy NMS: indices of the kept x1, y1, x2, y2 boxes, best score first; a box is suppressed by a
    kept one when their IoU is strictly above `iou_threshold` (torchvision's rule). Ties keep input order."""
    order = np.argsort(-scores, kind="stable")
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    keep = []
    while order.size:
        best, rest = order[0], order[1:]
        keep.append(best)
        width = np.clip(
            np.minimum(boxes[best, 2], boxes[rest, 2]) - np.maximum(boxes[best, 0], boxes[rest, 0]), 0, None
        )
        height = np.clip(
            np.minimum(boxes[best, 3], boxes[rest, 3]) - np.maximum(boxes[best, 1], boxes[rest, 1]), 0, None
        )
        overlap = width * height
        union = areas[best] + areas[rest] - overlap
        iou = np.divide(overlap, union, out=np.zeros_like(overlap), where=union > 0)
        order = rest[iou <= iou_threshold]
    return np.asarray(keep, dtype=np.intp)


def postprocess(
    output: np.ndarray,
    input_size: tuple[int, int],
    scale: float,
    image_shape: tuple[int, int],
    *,
    score_threshold: float,
    nms_iou_threshold: float,
    output_format: OutputFormat = "auto",
    source: str = "YOLOX output",
) -> np.ndarray:
    """(N, 5) x1, y1, x2, y2, score of the people in a YOLOX output [1, A, 5 + C], in image pixels."""
    grid, strides = anchor_grid(input_size)
    if output.ndim != 3 or output.shape[0] != 1 or output.shape[1] != grid.shape[0] or output.shape[2] < 6:
        raise InputError(
            f"{source}: shape {list(output.shape)}; expected [1, {grid.shape[0]}, 5 + classes] for a "
            f"{input_size[0]}x{input_size[1]} input with strides {'/'.join(map(str, STRIDES))}"
        )
    predictions = output[0]
    objectness = predictions[:, 4]
    if objectness.min() < 0.0 or objectness.max() > 1.0:
        raise InputError(
            f"{source}: objectness outside [0, 1]; the graph does not end in YOLOX's sigmoid outputs"
        )
    class_scores = predictions[:, 5:]
    best_class = np.argmax(class_scores, axis=1)
    scores = objectness * class_scores[np.arange(class_scores.shape[0]), best_class]
    keep = (best_class == PERSON_CLASS) & (scores >= score_threshold)
    decoded = (
        looks_decoded(predictions, grid, strides) if output_format == "auto" else output_format == "decoded"
    )
    if decoded:
        centre_size = predictions[keep, :4]
    else:
        centre_size = decode_boxes(predictions[keep], grid[keep], strides[keep])
    half = centre_size[:, 2:4] / 2.0
    boxes = np.concatenate([centre_size[:, :2] - half, centre_size[:, :2] + half], axis=1).astype(np.float64)
    boxes /= scale
    height, width = image_shape
    boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0.0, width)
    boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0.0, height)
    scores = scores[keep].astype(np.float64)
    # Boxes entirely outside the image collapse to zero width or height: nothing left to track.
    visible = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    boxes, scores = boxes[visible], scores[visible]
    kept = nms(boxes, scores, nms_iou_threshold)
    return np.concatenate([boxes[kept], scores[kept, None]], axis=1).reshape(-1, 5)


def _fetch_nano(destination: Path) -> str:
    return (
        f"mkdir -p {destination.parent} && curl -L -o {destination} "
        "https://github.com/Megvii-BaseDetection/YOLOX/releases/download/0.1.1rc0/yolox_nano.onnx"
    )


def _fetch_bytetrack(destination: Path) -> str:
    return (
        "git clone https://github.com/ifzhang/ByteTrack && cd ByteTrack && "
        "(get pretrained/bytetrack_x_mot17.pth.tar from the README's model zoo link) && "
        "python3 tools/export_onnx.py -f exps/example/mot/yolox_x_mix_det.py "
        f"-c pretrained/bytetrack_x_mot17.pth.tar --output-name {destination}  "
        "# then run with preprocessing 'bytetrack'"
    )


KNOWN_WEIGHTS = (
    KnownWeights(DEFAULT_MODEL, "YOLOX-nano 416x416 (COCO, default)", _fetch_nano),
    KnownWeights(BYTETRACK_MODEL, "YOLOX-X 800x1440 (ByteTrack MOT17)", _fetch_bytetrack),
)


def model_status() -> list[ModelStatus]:
    """The YOLOX weights `grasp-viewer models` reports: the default nano and ByteTrack's YOLOX-X."""
    return weights_statuses("--detector yolox", KNOWN_WEIGHTS)


def default_model_path() -> Path:
    """The default YOLOX-nano weights from the model directories, or InputError saying where it looked."""
    return default_weights(KNOWN_WEIGHTS[0], _WHAT)


class YoloxDetector:
    """People from a YOLOX ONNX model.

    model_path: the .onnx file (default: detector/yolox_nano_416x416.onnx in the model directories).
    score_threshold: minimum objectness * class score (0.1, OC-SORT's detector confidence).
    nms_iou_threshold: NMS IoU (0.7, as OC-SORT).
    preprocessing: "yolox" (BGR 0-255) or "bytetrack" (legacy RGB ImageNet-normalised); see the module.
    output_format: "auto" (recognise raw vs decoded-in-graph outputs), "raw" or "decoded".
    input_size: (height, width) for graphs with a dynamic input size; a static size is read from the model.
    threads: onnxruntime intra-op threads (default: the usable cores).
    """

    cheap = False

    def __init__(
        self,
        model_path: Path | None = None,
        *,
        score_threshold: float = 0.1,
        nms_iou_threshold: float = 0.7,
        preprocessing: Preprocessing = "yolox",
        output_format: OutputFormat = "auto",
        input_size: tuple[int, int] | None = None,
        threads: int | None = None,
    ) -> None:
        if preprocessing not in ("yolox", "bytetrack"):
            raise InputError(f"YOLOX preprocessing must be 'yolox' or 'bytetrack', got {preprocessing!r}")
        if output_format not in ("auto", "raw", "decoded"):
            raise InputError(f"YOLOX output format must be auto, raw or decoded, got {output_format!r}")
        if not 0.0 <= score_threshold <= 1.0 or not 0.0 <= nms_iou_threshold <= 1.0:
            raise InputError(
                f"YOLOX thresholds must lie in [0, 1], got score {score_threshold}, "
                f"NMS IoU {nms_iou_threshold}"
            )
        self.model: OnnxModel = load_onnx_model(
            default_model_path() if model_path is None else Path(model_path), what=_WHAT, threads=threads
        )
        self.input_size = resolve_input_size(self.model, input_size, _WHAT)
        if self.model.batch_size not in (None, 1):
            raise InputError(f"{self.model.path}: {_WHAT} input {self.model.shape_text()}; expected batch 1")
        if any(side % max(STRIDES) for side in self.input_size):
            raise InputError(
                f"{self.model.path}: {_WHAT} input {self.model.shape_text()}; height and width must be "
                f"multiples of {max(STRIDES)}"
            )
        self._check_output_shape()
        self.score_threshold = float(score_threshold)
        self.nms_iou_threshold = float(nms_iou_threshold)
        self.preprocessing: Preprocessing = preprocessing
        self.output_format: OutputFormat = output_format

    def _check_output_shape(self) -> None:
        """Reject at load time a graph whose static output cannot be YOLOX's [1, A, 5 + C]."""
        anchors = anchor_grid(self.input_size)[0].shape[0]
        shape = self.model.output_shape
        wrong_rank = len(shape) != 3
        wrong_anchors = not wrong_rank and shape[1] is not None and shape[1] != anchors
        too_narrow = not wrong_rank and shape[2] is not None and shape[2] < 6
        if wrong_rank or wrong_anchors or too_narrow:
            found = ["?" if d is None else d for d in shape]
            raise InputError(
                f"{self.model.path}: {_WHAT} output shape {found}; expected [1, {anchors}, 5 + classes] "
                f"for its {self.input_size[0]}x{self.input_size[1]} input"
            )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "yolox",
            "model": self.model.path.name,
            "model_sha256": self.model.sha256,
            "input_size_hw": list(self.input_size),
            "preprocessing": self.preprocessing,
            "output_format": self.output_format,
            "classes": "person (class 0) where it is the best class",
            "score_threshold": self.score_threshold,
            "nms_iou_threshold": self.nms_iou_threshold,
        }

    def check_sequence(self, info: SequenceInfo) -> None:
        """Boxes come from the sequence's own frames: nothing to check."""

    def detect(self, frame: FrameContext) -> np.ndarray:
        image = frame.image
        batch, scale = letterbox(image, self.input_size, self.preprocessing)
        output = self.model.run(batch)
        return postprocess(
            output,
            self.input_size,
            scale,
            (int(image.shape[0]), int(image.shape[1])),
            score_threshold=self.score_threshold,
            nms_iou_threshold=self.nms_iou_threshold,
            output_format=self.output_format,
            source=f"{self.model.path.name} output on frame {frame.index}",
        )
