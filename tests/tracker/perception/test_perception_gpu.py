"""The torch adapters' GPU path, checked against the CPU float32 path on tiny random models of the real
architectures: the decoder's box batching (on the CPU), reduced precision under autocast (bfloat16 on the
CPU, which runs the same autocast code as CUDA's float16), and CUDA itself (skipped without a GPU).

Stated tolerances, on these random-weight models: batching changes mask logits by at most 1e-4 and no
mask pixel; half precision keeps every box's mask within IoU 0.9 of the float32 one and the depth
network's output within 1% of its mean magnitude on average."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("sam2.modeling.backbones.vitdet", reason="needs efficient-track-anything (EfficientTAM)")

from tests.helpers.tiny_models import (  # noqa: E402
    BOXES,
    FAST_INPUT,
    TINY,
    frame_of,
    random_image,
    save_checkpoint,
    tiny_depth_anything,
)
from tracker.errors import InputError  # noqa: E402
from tracker.masks import InstanceMask  # noqa: E402
from tracker.perception import depth_anything as da  # noqa: E402
from tracker.perception import efficienttam as et  # noqa: E402

needs_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
MANY_BOXES = np.vstack([BOXES, BOXES[:2] + 5.0, [[30.0, 40.0, 90.0, 115.0]]])
MASK_IOU_HALF = 0.9
DEPTH_RELATIVE_HALF = 0.01


@pytest.fixture(scope="module")
def tam_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_checkpoint(TINY, tmp_path_factory.mktemp("tam") / TINY.checkpoint_file)


@pytest.fixture(scope="module")
def depth_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("depth") / "Depth-Anything-V2-Small-hf"
    tiny_depth_anything("relative").save_pretrained(folder)
    return folder


def mask_iou(a: InstanceMask, b: InstanceMask, shape: tuple[int, int]) -> float:
    fa, fb = a.to_full(shape), b.to_full(shape)
    union = np.count_nonzero(fa | fb)
    return 1.0 if union == 0 else np.count_nonzero(fa & fb) / union


def test_all_boxes_in_one_batch_match_one_box_at_a_time(tam_checkpoint: Path) -> None:
    image = random_image(3)
    one = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, boxes_per_batch=1)
    every = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, boxes_per_batch=len(MANY_BOXES))
    assert et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY).boxes_per_batch == et.CPU_BOXES_PER_BATCH
    np.testing.assert_allclose(
        every.mask_logits(image, MANY_BOXES), one.mask_logits(image, MANY_BOXES), atol=1e-4
    )
    for a, b in zip(
        every.segment(frame_of(image), MANY_BOXES), one.segment(frame_of(image), MANY_BOXES), strict=True
    ):
        np.testing.assert_array_equal(a.to_full(image.shape[:2]), b.to_full(image.shape[:2]))


def check_half_masks(reference: et.EfficientTAMSegmenter, half: et.EfficientTAMSegmenter) -> None:
    image = random_image(4)
    shape = image.shape[:2]
    ious = [
        mask_iou(a, b, shape)
        for a, b in zip(
            reference.segment(frame_of(image), MANY_BOXES),
            half.segment(frame_of(image), MANY_BOXES),
            strict=True,
        )
    ]
    print(f"EfficientTAM {half.dtype} vs float32 mask IoU per box: {np.round(ious, 3).tolist()}")
    assert min(ious) >= MASK_IOU_HALF


def check_half_depth(reference: da.DepthAnythingV2, half: da.DepthAnythingV2) -> None:
    """The network's raw output: a random model's is nearly flat, so the [0, 255] rescaling of relative
    depth would blow its rounding up into the whole range; a trained model's spans it."""
    image = np.random.default_rng(5).integers(0, 256, (90, 120, 3), dtype=np.uint8)
    a, b = reference.predict_raw(image), half.predict_raw(image)
    relative = np.abs(a - b).mean() / np.abs(a).mean()
    print(f"Depth Anything {half.dtype} vs float32, raw output: mean |diff| / mean |output| {relative:.2e}")
    assert b.dtype == np.float32 and relative <= DEPTH_RELATIVE_HALF


def test_bfloat16_autocast_on_the_cpu_stays_within_the_tolerance(
    tam_checkpoint: Path, depth_checkpoint: Path
) -> None:
    reference = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY)
    half = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, precision="bfloat16")
    assert reference.dtype == "float32" and "precision" not in reference.describe()
    assert half.describe()["precision"] == "autocast-bfloat16"
    check_half_masks(reference, half)
    check_half_depth(
        da.DepthAnythingV2(depth_checkpoint, input_size=FAST_INPUT),
        da.DepthAnythingV2(depth_checkpoint, input_size=FAST_INPUT, precision="bfloat16"),
    )


def test_float16_needs_cuda_and_unknown_precisions_are_refused(tam_checkpoint: Path) -> None:
    with pytest.raises(InputError, match="float16 needs a CUDA device"):
        et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, precision="float16", device="cpu")
    with pytest.raises(InputError, match="unknown precision"):
        et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, precision="half")  # type: ignore[arg-type]


@needs_cuda
def test_cuda_half_precision_matches_the_cpu_path(tam_checkpoint: Path, depth_checkpoint: Path) -> None:
    cuda = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, device="cuda")
    assert cuda.dtype == "float16" and cuda.boxes_per_batch is None
    check_half_masks(et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY), cuda)
    check_half_depth(
        da.DepthAnythingV2(depth_checkpoint, input_size=FAST_INPUT),
        da.DepthAnythingV2(depth_checkpoint, input_size=FAST_INPUT, device="cuda"),
    )


@needs_cuda
def test_cuda_float32_matches_the_cpu_path_closely(tam_checkpoint: Path) -> None:
    image = random_image(6)
    cpu = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY)
    cuda = et.EfficientTAMSegmenter(tam_checkpoint, arch=TINY, device="cuda", precision="float32")
    np.testing.assert_allclose(
        cuda.mask_logits(image, MANY_BOXES), cpu.mask_logits(image, MANY_BOXES), atol=1e-2
    )
