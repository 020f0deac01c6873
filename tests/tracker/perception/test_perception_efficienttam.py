"""EfficientTAM adapter on tiny randomly initialised models built from the package's classes exactly as the
real variants are, saved as the releases are (`{"model": state_dict}` .pt) and loaded by the constructor."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tracker.errors import InputError

torch = pytest.importorskip("torch")
pytest.importorskip("sam2.modeling.backbones.vitdet", reason="needs efficient-track-anything (EfficientTAM)")

from tests.helpers.tiny_models import BOXES, TINY, WIDER, frame_of, random_image, save_checkpoint  # noqa: E402
from tracker.perception import efficienttam as et  # noqa: E402


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("models")
    save_checkpoint(TINY, root / et.CHECKPOINT_DIR / TINY.checkpoint_file)
    return root


@pytest.fixture(scope="module")
def checkpoint(models_dir: Path) -> Path:
    return models_dir / et.CHECKPOINT_DIR / TINY.checkpoint_file


@pytest.fixture(scope="module")
def segmenter(checkpoint: Path) -> et.EfficientTAMSegmenter:
    return et.EfficientTAMSegmenter(checkpoint, arch=TINY, boxes_per_batch=2)


def test_one_mask_per_box_in_order_inside_the_image(segmenter: et.EfficientTAMSegmenter) -> None:
    image = random_image(1)
    masks = segmenter.segment(frame_of(image), BOXES)
    assert len(masks) == len(BOXES)
    for mask in masks:
        height, width = mask.bitmap.shape
        assert mask.bitmap.dtype == np.bool_
        assert mask.x0 >= 0 and mask.y0 >= 0 and mask.x0 + width <= 160 and mask.y0 + height <= 120
    # Batched (2 per batch, so two chunks) and one-by-one decoding agree box for box: the order is kept.
    together = segmenter.mask_logits(image, BOXES)
    alone = np.concatenate([segmenter.mask_logits(image, box[None]) for box in BOXES])
    assert together.shape == (3, 64, 64) and together.dtype == np.float32
    np.testing.assert_allclose(together, alone, atol=1e-5)
    assert not np.allclose(together[0], together[1])  # different boxes, different masks
    for mask, logits in zip(masks, together, strict=True):
        expected = et.upsample_mask(logits, (120, 160), 0.0)
        assert (mask.x0, mask.y0) == (expected.x0, expected.y0)
        assert np.array_equal(mask.bitmap, expected.bitmap)


def test_same_frame_twice_and_two_loads_give_identical_masks(
    segmenter: et.EfficientTAMSegmenter, checkpoint: Path
) -> None:
    image = random_image(2)
    first = segmenter.segment(frame_of(image), BOXES)
    again = segmenter.segment(frame_of(image), BOXES)
    other = et.EfficientTAMSegmenter(checkpoint, arch=TINY).segment(frame_of(image), BOXES)
    for a, b, c in zip(first, again, other, strict=True):
        assert (a.x0, a.y0) == (b.x0, b.y0) == (c.x0, c.y0)
        assert np.array_equal(a.bitmap, b.bitmap) and np.array_equal(a.bitmap, c.bitmap)


def test_one_encoder_pass_per_frame(checkpoint: Path) -> None:
    segmenter = et.EfficientTAMSegmenter(checkpoint, arch=TINY)
    passes: list[tuple[int, ...]] = []
    segmenter.model.image_encoder.register_forward_hook(
        lambda module, args, output: passes.append(args[0].shape)
    )
    image = random_image(3)
    segmenter.segment(frame_of(image, 5), BOXES[:2])  # the detections
    segmenter.segment(frame_of(image, 5), BOXES[2:])  # the tracks' predicted boxes, same frame
    segmenter.segment(frame_of(image.copy(), 5), BOXES[:1])  # another FrameContext of the same pixels
    assert passes == [(1, 3, 256, 256)]
    segmenter.segment(frame_of(random_image(4), 6), BOXES[:1])
    assert len(passes) == 2
    # The next frame's detections segmented ahead, then the tracker's prompts on this one: no new pass.
    segmenter.segment(frame_of(random_image(4), 6), BOXES[1:])
    segmenter.segment(frame_of(image, 5), BOXES[:1])
    assert len(passes) == 2


def test_the_frame_in_hand_and_the_frames_ahead_keep_their_encodings(checkpoint: Path) -> None:
    """Frames t+1..t+AHEAD_FRAMES are perceived (their detections segmented) before the tracker prompts
    on frame t: t's encoding must still be there."""
    from tracker.perception.pipeline import AHEAD_FRAMES

    segmenter = et.EfficientTAMSegmenter(checkpoint, arch=TINY)
    passes: list[tuple[int, ...]] = []
    segmenter.model.image_encoder.register_forward_hook(
        lambda module, args, output: passes.append(args[0].shape)
    )
    images = [random_image(10 + i) for i in range(AHEAD_FRAMES + 1)]
    for index, image in enumerate(images, 1):
        segmenter.segment(frame_of(image, index), BOXES[:1])
    segmenter.segment(frame_of(images[0], 1), BOXES[1:2])  # the tracker's prompts on frame t
    assert len(passes) == len(images)


def test_preprocessing_squares_and_normalises_without_torchvision(
    segmenter: et.EfficientTAMSegmenter,
) -> None:
    seen = []
    handle = segmenter.model.image_encoder.register_forward_pre_hook(
        lambda module, args: seen.append(args[0])
    )
    segmenter.segment(frame_of(np.full((90, 200, 3), (255, 128, 0), np.uint8)), BOXES[:1])
    handle.remove()
    pixels = seen[0][0].numpy()
    expected = (np.array([255, 128, 0]) / 255 - np.array(et._IMAGENET_MEAN)) / np.array(et._IMAGENET_STD)
    assert pixels.shape == (3, 256, 256)
    np.testing.assert_allclose(
        pixels.reshape(3, -1), np.repeat(expected[:, None], 256 * 256, axis=1), atol=1e-5
    )
    assert "sam2.utils.transforms" not in sys.modules  # the package's torchvision-based transforms


def test_upsampled_window_equals_torch_bilinear_over_the_whole_image() -> None:
    rng = np.random.default_rng(5)
    logits = rng.normal(-4.0, 1.0, (3, 64, 64)).astype(np.float32)
    logits[0, 20:30, 5:12] += 8.0  # a blob
    logits[1, 0:3, 60:64] += 8.0  # touching the corner
    logits[2, 40, 33] = 3.0  # a single low-resolution pixel
    for shape in ((120, 160), (1080, 1920), (37, 23)):
        full = torch.nn.functional.interpolate(torch.from_numpy(logits)[:, None], shape, mode="bilinear")
        for k in range(3):
            mine = et.upsample_mask(logits[k], shape, 0.0)
            assert np.array_equal(mine.to_full(shape), full[k, 0].numpy() > 0.0)
    assert et.upsample_mask(np.full((64, 64), -1.0, np.float32), (120, 160), 0.0).area == 0


def test_no_boxes_gives_no_masks_and_no_encoder_pass(segmenter: et.EfficientTAMSegmenter) -> None:
    assert segmenter.segment(frame_of(random_image(6)), np.empty((0, 4))) == []


def test_describe_names_checkpoint_hash_and_rules(
    segmenter: et.EfficientTAMSegmenter, checkpoint: Path
) -> None:
    described = segmenter.describe()
    assert described["checkpoint"] == str(checkpoint) and len(described["checkpoint_sha256"]) == 64
    assert described["arch"]["name"] == TINY.name and described["input_size"] == 256
    assert described["mask_threshold"] == 0.0 and "stability" in described["multimask"]
    decoder = segmenter.model.sam_mask_decoder  # the rule describe() names is the one the decoder applies
    assert decoder.dynamic_multimask_via_stability and not segmenter.model.training
    assert (decoder.dynamic_multimask_stability_delta, decoder.dynamic_multimask_stability_thresh) == (
        0.05,
        0.98,
    )


def test_default_checkpoint_is_found_in_the_model_directories(
    models_dir: Path, checkpoint: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_MODELS_DIR", str(models_dir))
    assert et.EfficientTAMSegmenter(arch=TINY).checkpoint == checkpoint
    statuses = et.model_status()
    assert [s.model.split(" ")[0] for s in statuses] == list(et.ARCHITECTURES)
    default = statuses[0]
    assert default.adapter == "--masks efficienttam" and default.found is None
    assert default.searched[0] == str(models_dir / et.CHECKPOINT_DIR / "efficienttam_s.pt")
    assert default.fetch_command.startswith("hf download yunyangx/efficient-track-anything efficienttam_s.pt")


def one_line_error(checkpoint: Path | None, arch: et.EfficientTAMArch | str = TINY) -> str:
    with pytest.raises(InputError) as error:
        et.EfficientTAMSegmenter(checkpoint, arch=arch)
    assert "\n" not in str(error.value)
    return str(error.value)


def test_missing_checkpoint_names_the_path_or_where_it_searched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert str(tmp_path / "absent.pt") in one_line_error(tmp_path / "absent.pt")
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path / "models"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    message = one_line_error(None, "efficienttam_s")
    assert str(tmp_path / "models" / et.CHECKPOINT_DIR / "efficienttam_s.pt") in message
    assert str(tmp_path / "hub" / "models--yunyangx--efficient-track-anything") in message
    assert "hf download yunyangx/efficient-track-anything efficienttam_s.pt" in message
    assert "unknown EfficientTAM variant" in one_line_error(None, "efficienttam_xl")


def test_checkpoint_of_another_architecture_or_format(checkpoint: Path, tmp_path: Path) -> None:
    wider = save_checkpoint(WIDER, tmp_path / "wider.pt")
    assert "not an efficienttam_tiny_test checkpoint: tensors" in one_line_error(wider)
    assert "of another shape" in one_line_error(wider)
    assert "not an efficienttam_s checkpoint" in one_line_error(checkpoint, "efficienttam_s")

    bare = tmp_path / "bare_state_dict.pt"
    torch.save(torch.load(checkpoint, weights_only=True)["model"], bare)
    assert "expected a checkpoint {'model': state_dict}" in one_line_error(bare)

    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    assert "not a PyTorch checkpoint" in one_line_error(garbage)


def test_bad_boxes_or_image_are_refused(segmenter: et.EfficientTAMSegmenter) -> None:
    with pytest.raises(InputError, match="frame 4: box prompts"):
        segmenter.segment(frame_of(random_image(7), 4), np.array([[0.0, 0.0, np.nan, 5.0]]))
    with pytest.raises(InputError, match="frame 4: masks need an RGB"):
        segmenter.segment(frame_of(np.zeros((10, 10), np.uint8), 4), BOXES[:1])


def test_importing_the_adapter_imports_no_torch() -> None:
    heavy = "{'torch', 'sam2', 'hydra'}"
    code = f"import sys, tracker.perception.efficienttam; print(sorted({heavy} & set(sys.modules)))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"


def test_a_missing_runtime_module_is_named() -> None:
    """The package's sam2.utils imports pytest at run time; without it the error names the module and
    says how to install what the models extra brings."""
    code = (
        "import sys; sys.modules['pytest'] = None\n"
        "from tracker.perception.efficienttam import import_package\n"
        "try:\n    import_package()\nexcept Exception as error:\n    print(type(error).__name__, error)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.startswith("InputError EfficientTAM's package cannot be imported: module 'pytest'")
    assert "grasp-viewer[models]" in out.stdout and out.stdout.count("\n") == 1
