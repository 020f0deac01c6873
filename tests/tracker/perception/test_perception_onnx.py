"""YOLOX and ReID through onnxruntime: preprocessing and decoding math on hand-built arrays, tiny ONNX
graphs built here for the load/shape checks and the batching paths, and the two real models on TUD."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.shared_data import MODELS, MOT15
from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo, read_ground_truth
from tracker.io.sequence import FrameContext
from tracker.perception.onnx_models import find_weights, load_onnx_model
from tracker.perception.reid import IMAGENET_MEAN_RGB, IMAGENET_STD_RGB, OnnxReidEmbedder, crop_batch
from tracker.perception.yolox import (
    YoloxDetector,
    anchor_grid,
    letterbox,
    looks_decoded,
    nms,
    postprocess,
)

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

TUD = MOT15 / "TUD-Stadtmitte"
YOLOX_NANO = MODELS / "detector" / "yolox_nano_416x416.onnx"
OSNET = MODELS / "reid" / "osnet_x0_25_msmt17.onnx"


@dataclass
class ImageSequence:
    """The least a FrameContext needs: images by frame number and the sequence size."""

    images: dict[int, np.ndarray] = field(default_factory=dict)
    folder: Path | None = None
    source: str = "test"
    camera: Camera | None = None

    @property
    def info(self) -> SequenceInfo:
        height, width = next(iter(self.images.values())).shape[:2] if self.images else (480, 640)
        return SequenceInfo("test", 1000, width, height, 25.0)

    def image(self, frame: int) -> np.ndarray:
        if frame not in self.images:
            bgr = cv2.imread(str(self.folder / f"{frame:06d}.jpg"))
            self.images[frame] = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        return self.images[frame]


def frame_of(image: np.ndarray, index: int = 1) -> FrameContext:
    return FrameContext(ImageSequence({index: image}), index)


def save_model(path: Path, nodes, inputs, outputs, initializers=()) -> Path:
    graph = helper.make_graph(nodes, "test", inputs, outputs, initializer=list(initializers))
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8  # what every onnxruntime of the last years reads
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def constant_output_model(path: Path, input_shape: list, output: np.ndarray) -> Path:
    """A graph that ignores its image input and returns a fixed array: a stand-in YOLOX head."""
    image = helper.make_tensor_value_info("images", TensorProto.FLOAT, input_shape)
    result = helper.make_tensor_value_info("output", TensorProto.FLOAT, list(output.shape))
    node = helper.make_node(
        "Constant", [], ["output"], value=numpy_helper.from_array(output.astype(np.float32))
    )
    return save_model(path, [node], [image], [result])


def mean_colour_model(path: Path, input_shape: list) -> Path:
    """A 'ReID' graph whose embedding is the mean of each input channel: (N, 3, H, W) -> (N, 3)."""
    image = helper.make_tensor_value_info("images", TensorProto.FLOAT, input_shape)
    result = helper.make_tensor_value_info("output", TensorProto.FLOAT, [input_shape[0], 3])
    node = helper.make_node("ReduceMean", ["images"], ["output"], axes=[2, 3], keepdims=0)
    return save_model(path, [node], [image], [result])


# --- letterbox, grid and decoding --------------------------------------------------------------------------


def test_letterbox_keeps_ratio_pads_114_and_swaps_to_bgr() -> None:
    image = np.zeros((100, 200, 3), np.uint8)
    image[..., 0] = 255  # pure red in RGB
    batch, scale = letterbox(image, (64, 96), "yolox")
    assert batch.shape == (1, 3, 64, 96) and batch.dtype == np.float32
    assert scale == pytest.approx(0.48)  # min(64 / 100, 96 / 200)
    # Resized to int(200 * 0.48) x int(100 * 0.48) = 96 x 48 at the top-left; the rest is padding.
    assert (batch[0, :, 48:, :] == 114).all()
    assert (batch[0, 2, :48, :] == 255).all() and (batch[0, 0, :48, :] == 0).all()  # BGR: red is last


def test_letterbox_bytetrack_normalises_after_padding() -> None:
    image = np.full((10, 10, 3), 255, np.uint8)
    batch, scale = letterbox(image, (32, 64), "bytetrack")
    assert scale == pytest.approx(3.2)
    expected_pad = (114 / 255 - IMAGENET_MEAN_RGB) / IMAGENET_STD_RGB
    expected_white = (1.0 - IMAGENET_MEAN_RGB) / IMAGENET_STD_RGB
    np.testing.assert_allclose(batch[0, :, 0, 40], expected_pad, rtol=1e-6)
    np.testing.assert_allclose(batch[0, :, 0, 0], expected_white, rtol=1e-6)


def test_anchor_grid_order_matches_yolox() -> None:
    grid, strides = anchor_grid((64, 96))
    assert grid.shape == (8 * 12 + 4 * 6 + 2 * 3, 2)
    assert grid[1].tolist() == [1, 0] and grid[12].tolist() == [0, 1]  # x varies fastest
    assert strides[95, 0] == 8 and strides[96, 0] == 16 and grid[96].tolist() == [0, 0]
    assert strides[-1, 0] == 32 and grid[-1].tolist() == [2, 1]


def hand_built_output() -> np.ndarray:
    """Raw [1, 126, 7] output (2 classes) for a 64x96 input: one person, its weaker duplicate, a
    confident non-person, and a person below the score threshold."""
    output = np.zeros((1, 126, 7), np.float32)
    person = 96 + 1 * 6 + 2  # stride 16, cell x = 2, y = 1
    output[0, person] = [0.5, 0.25, math.log(2.0), math.log(3.0), 0.9, 0.8, 0.1]
    output[0, person + 1] = [-0.25, 0.25, math.log(2.0), math.log(3.0), 0.8, 0.8, 0.1]  # 4 px right
    output[0, 5] = [0.0, 0.0, 1.0, 1.0, 0.9, 0.3, 0.9]  # best class is 1: not a person
    output[0, 120] = [0.0, 0.0, 0.0, 0.0, 0.2, 0.4, 0.1]  # score 0.08 < 0.1
    return output


# (2 + 0.5) * 16 = 40, (1 + 0.25) * 16 = 20, w = 2 * 16 = 32, h = 3 * 16 = 48; input -> image scale 0.5;
# y1 = (20 - 24) / 0.5 = -8 is clipped to 0. Score 0.9 * 0.8.
EXPECTED_PERSON = [48.0, 0.0, 112.0, 88.0, 0.72]


def test_decoding_by_hand() -> None:
    dets = postprocess(
        hand_built_output(), (64, 96), 0.5, (128, 192), score_threshold=0.1, nms_iou_threshold=0.7
    )
    np.testing.assert_allclose(dets, [EXPECTED_PERSON], rtol=1e-5)


def test_decoded_in_graph_outputs_are_recognised() -> None:
    raw = hand_built_output()
    grid, strides = anchor_grid((64, 96))
    decoded = raw.copy()
    decoded[0, :, :2] = (raw[0, :, :2] + grid) * strides
    decoded[0, :, 2:4] = np.exp(raw[0, :, 2:4]) * strides
    assert not looks_decoded(raw[0], grid, strides) and looks_decoded(decoded[0], grid, strides)
    for output_format in ("auto", "decoded"):
        dets = postprocess(
            decoded, (64, 96), 0.5, (128, 192), score_threshold=0.1, nms_iou_threshold=0.7,
            output_format=output_format,
        )  # fmt: skip
        np.testing.assert_allclose(dets, [EXPECTED_PERSON], rtol=1e-5)


def test_duplicate_survives_a_looser_nms() -> None:
    # The duplicate is shifted 8 px at image scale: IoU = 56 / 72 = 0.78.
    output = hand_built_output()
    dets = postprocess(output, (64, 96), 0.5, (128, 192), score_threshold=0.1, nms_iou_threshold=0.77)
    assert len(dets) == 1
    dets = postprocess(output, (64, 96), 0.5, (128, 192), score_threshold=0.1, nms_iou_threshold=0.78)
    assert len(dets) == 2 and dets[1].tolist() == pytest.approx([56.0, 0.0, 120.0, 88.0, 0.64])


def test_nms_suppresses_only_strictly_above_threshold() -> None:
    boxes = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [0, 0, 10, 10], [50, 50, 60, 60]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    # IoU(0, 1) = 50 / 150 = 1/3; IoU(0, 2) = 1.
    assert nms(boxes, scores, 0.5).tolist() == [3, 0, 1]
    assert nms(boxes, scores, 1.0 / 3.0).tolist() == [3, 0, 1]
    assert nms(boxes, scores, 0.3).tolist() == [3, 0]
    assert nms(np.empty((0, 4)), np.empty(0), 0.5).tolist() == []


def test_bad_outputs_are_one_line_errors() -> None:
    with pytest.raises(InputError, match=r"shape \[1, 100, 7\]; expected \[1, 126"):
        postprocess(np.zeros((1, 100, 7), np.float32), (64, 96), 1.0, (64, 96),
                    score_threshold=0.1, nms_iou_threshold=0.7)  # fmt: skip
    logits = hand_built_output()
    logits[0, 0, 4] = 3.0
    with pytest.raises(InputError, match="objectness outside"):
        postprocess(logits, (64, 96), 1.0, (64, 96), score_threshold=0.1, nms_iou_threshold=0.7)


# --- tiny ONNX graphs through the real loading path --------------------------------------------------------


def test_yolox_runs_a_graph_end_to_end(tmp_path: Path) -> None:
    path = constant_output_model(tmp_path / "fake_yolox.onnx", [1, 3, 64, 96], hand_built_output())
    detector = YoloxDetector(path)
    assert detector.input_size == (64, 96)
    dets = detector.detect(frame_of(np.zeros((128, 192, 3), np.uint8)))
    np.testing.assert_allclose(dets, [EXPECTED_PERSON], rtol=1e-5)
    description = detector.describe()
    assert description["kind"] == "yolox" and len(description["model_sha256"]) == 64
    assert description["score_threshold"] == 0.1 and description["nms_iou_threshold"] == 0.7


def test_missing_weights_are_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"YOLOX detector weights .*nope\.onnx do not exist"):
        YoloxDetector(tmp_path / "nope.onnx")
    with pytest.raises(InputError, match=r"ReID weights .*nope\.onnx do not exist"):
        OnnxReidEmbedder(tmp_path / "nope.onnx")


def test_unexpected_input_shape_is_an_input_error(tmp_path: Path) -> None:
    grey = constant_output_model(tmp_path / "grey.onnx", [1, 1, 64, 96], hand_built_output())
    with pytest.raises(InputError) as error:
        YoloxDetector(grey)
    message = str(error.value)
    assert "grey.onnx" in message and "[1, 1, 64, 96]" in message and "\n" not in message
    odd = constant_output_model(tmp_path / "odd.onnx", [1, 3, 60, 96], np.zeros((1, 10, 7)))
    with pytest.raises(InputError, match=r"odd\.onnx.*multiples of 32"):
        YoloxDetector(odd)
    wrong_anchors = constant_output_model(tmp_path / "anchors.onnx", [1, 3, 64, 96], np.zeros((1, 10, 7)))
    with pytest.raises(InputError, match=r"anchors\.onnx.*output shape \[1, 10, 7\]"):
        YoloxDetector(wrong_anchors)


def test_garbage_file_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "garbage.onnx"
    path.write_bytes(b"not a model")
    with pytest.raises(InputError, match=r"garbage\.onnx: cannot load"):
        load_onnx_model(path, what="test")


def test_models_are_found_in_the_model_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path))
    (tmp_path / "detector").mkdir()
    constant_output_model(
        tmp_path / "detector" / "yolox_nano_416x416.onnx", [1, 3, 64, 96], hand_built_output()
    )
    searched, found = find_weights("detector/yolox_nano_416x416.onnx")
    assert found == tmp_path / "detector" / "yolox_nano_416x416.onnx" and searched[0] == found
    assert YoloxDetector().model.path == found
    with pytest.raises(InputError, match="no ReID weights given and none found"):
        OnnxReidEmbedder()


def test_crops_are_clipped_and_normalised() -> None:
    image = np.zeros((20, 30, 3), np.uint8)
    image[:, 10:] = (255, 0, 0)
    boxes = np.array([[10, 0, 30, 20], [-5, -5, 40, 40], [100, 0, 120, 10]], float)
    batch, visible = crop_batch(image, boxes, (16, 8), "imagenet")
    assert batch.shape == (3, 3, 16, 8) and visible.tolist() == [True, True, False]
    np.testing.assert_allclose(
        batch[0, :, 3, 3], (np.array([1.0, 0, 0]) - IMAGENET_MEAN_RGB) / IMAGENET_STD_RGB
    )
    assert (batch[2] == 0).all()
    raw, _ = crop_batch(image, boxes, (16, 8), "fastreid")
    np.testing.assert_array_equal(raw[0, :, 3, 3], [255, 0, 0])


@pytest.mark.parametrize("batch_dim", ["N", 1, 2])
def test_reid_batches_and_normalises(tmp_path: Path, batch_dim: str | int) -> None:
    path = mean_colour_model(tmp_path / "reid.onnx", [batch_dim, 3, 16, 8])
    embedder = OnnxReidEmbedder(path, normalisation="fastreid", max_batch_crops=2)
    image = np.zeros((40, 60, 3), np.uint8)
    image[:, :20] = (200, 0, 0)
    image[:, 20:40] = (0, 100, 0)
    image[:, 40:] = (0, 0, 50)
    boxes = np.array([[0, 0, 20, 40, 0.9], [20, 0, 40, 40, 0.8], [40, 0, 60, 40, 0.7], [70, 0, 80, 10, 0.5]])
    embeddings = embedder.embed(frame_of(image), boxes)
    assert embeddings.shape == (4, 3) and embeddings.dtype == np.float32
    np.testing.assert_allclose(embeddings[:3], np.eye(3), atol=1e-6)
    assert (embeddings[3] == 0).all()  # outside the image: no appearance
    assert embedder.embed(frame_of(image), np.empty((0, 5))).shape == (0, 3)
    assert embedder.describe()["normalisation"] == "fastreid"


@pytest.mark.parametrize(("output_shape", "shown"), [((1, 40, 6), "1, 40, 6"), ((2, 8), "2, 8"), ((8,), "8")])
def test_a_graph_that_gives_no_embedding_per_crop_is_no_reid_model(
    tmp_path: Path, output_shape: tuple[int, ...], shown: str
) -> None:
    """A detector's [1, anchors, 5 + classes] (the issue's YOLOX as --reid-model), a batch that does not
    match the input's, or no batch at all: refused as the model is opened, in one line."""
    path = constant_output_model(tmp_path / "detector.onnx", [1, 3, 16, 8], np.zeros(output_shape))
    with pytest.raises(InputError) as error:
        OnnxReidEmbedder(path)
    assert str(error.value) == (
        f"{path}: ReID output shape [{shown}]; expected one embedding per crop, [batch, D] "
        "(is this a ReID model?)"
    )


def test_reid_dynamic_crop_size_needs_an_input_size(tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "dynamic.onnx", ["N", 3, "H", "W"])
    with pytest.raises(InputError, match="dynamic height or width"):
        OnnxReidEmbedder(path)
    assert OnnxReidEmbedder(path, input_size=(384, 128), normalisation="fastreid").input_size == (384, 128)


# --- the real models on TUD-Stadtmitte ---------------------------------------------------------------------


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    width = np.clip(
        np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None
    )
    height = np.clip(
        np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None
    )
    overlap = width * height
    area = lambda boxes: (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])  # noqa: E731
    return overlap / (area(a)[:, None] + area(b)[None, :] - overlap)


def gt_boxes(frame: int) -> tuple[np.ndarray, np.ndarray]:
    gt = read_ground_truth(TUD / "gt" / "gt.txt")
    rows = gt.frames == frame
    boxes = gt.boxes[rows].copy()
    boxes[:, 2:] += boxes[:, :2]
    return gt.ids[rows], boxes


@pytest.mark.shared("models", "detector", "yolox_nano_416x416.onnx")
@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_yolox_nano_finds_tud_people() -> None:
    detector = YoloxDetector(YOLOX_NANO)
    sequence = ImageSequence(folder=TUD / "img1")
    found = total = 0
    for index in (1, 40, 80, 120, 160):
        dets = detector.detect(FrameContext(sequence, index))
        assert dets.shape[1] == 5 and (dets[:, 2] <= 640).all() and (dets[:, 3] <= 480).all()
        _, truth = gt_boxes(index)
        found += int((iou_matrix(truth, dets[:, :4]).max(axis=1) >= 0.5).sum()) if len(dets) else 0
        total += len(truth)
    # The same frame as if the graph had been exported with decoding inside: "auto" must notice.
    image = sequence.image(1)
    batch, scale = letterbox(image, detector.input_size)
    raw = detector.model.run(batch)
    grid, strides = anchor_grid(detector.input_size)
    decoded = raw.copy()
    decoded[0, :, :2] = (raw[0, :, :2] + grid) * strides
    decoded[0, :, 2:4] = np.exp(raw[0, :, 2:4]) * strides
    assert not looks_decoded(raw[0], grid, strides) and looks_decoded(decoded[0], grid, strides)
    settings = {"score_threshold": 0.1, "nms_iou_threshold": 0.7}
    np.testing.assert_allclose(
        postprocess(decoded, detector.input_size, scale, image.shape[:2], **settings),
        detector.detect(FrameContext(sequence, 1)),
        rtol=1e-4,
    )
    recall = found / total
    print(f"YOLOX-nano person recall at IoU 0.5 on 5 TUD-Stadtmitte frames: {recall:.3f} ({found}/{total})")
    assert recall > 0.3


@pytest.mark.shared("models", "reid", "osnet_x0_25_msmt17.onnx")
@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_osnet_prefers_the_same_person_across_frames() -> None:
    embedder = OnnxReidEmbedder(OSNET)
    sequence = ImageSequence(folder=TUD / "img1")
    same, different = [], []
    for first in (1, 50, 100):
        ids_a, boxes_a = gt_boxes(first)
        ids_b, boxes_b = gt_boxes(first + 10)
        a = embedder.embed(FrameContext(sequence, first), boxes_a)
        b = embedder.embed(FrameContext(sequence, first + 10), boxes_b)
        assert a.shape == (len(ids_a), 512)
        np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, rtol=1e-5)
        cosine = a @ b.T
        is_same = ids_a[:, None] == ids_b[None, :]
        same += cosine[is_same].tolist()
        different += cosine[~is_same].tolist()
    print(
        f"OSNet x0.25 cosine, TUD-Stadtmitte GT boxes 10 frames apart: same person {np.mean(same):.3f} "
        f"({len(same)} pairs), different people {np.mean(different):.3f} ({len(different)} pairs)"
    )
    assert np.mean(same) > np.mean(different)


@pytest.mark.shared("models", "reid", "osnet_x0_25_msmt17.onnx")
@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_osnet_on_the_worker_pool_gives_the_embeddings_of_one_worker() -> None:
    """OSNet's graph has a fixed batch of one: its crops run side by side, one intra-op thread each; the
    embeddings are byte for byte those of one worker with onnxruntime's default threads."""
    pooled = OnnxReidEmbedder(OSNET, workers=3)
    serial = OnnxReidEmbedder(OSNET, workers=1)
    assert pooled.workers == 3 and serial.workers == 1
    sequence = ImageSequence(folder=TUD / "img1")
    for index in (1, 120):
        _, boxes = gt_boxes(index)
        frame = FrameContext(sequence, index)
        np.testing.assert_array_equal(pooled.embed(frame, boxes), serial.embed(frame, boxes))
