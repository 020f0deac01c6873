"""Depth Anything V2 adapter on tiny randomly initialised models of the real architecture, saved exactly as a
checkpoint folder is (config.json + model.safetensors) and loaded through the public constructor."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tracker.errors import InputError

pytest.importorskip("torch")
pytest.importorskip("transformers")

from tests.helpers.tiny_models import FAST_INPUT, frame_of, tiny_depth_anything
from tracker.perception import depth_anything as da


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("depth_anything")
    folders = {
        "relative": root / "Depth-Anything-V2-Small-hf",
        "metric": root / "Depth-Anything-V2-Metric-Indoor-Small-hf",
    }
    for kind, folder in folders.items():
        tiny_depth_anything(kind).save_pretrained(folder)
    return folders


def test_checkpoint_folder_looks_like_the_real_one(checkpoints: dict[str, Path]) -> None:
    assert sorted(p.name for p in checkpoints["relative"].iterdir()) == ["config.json", "model.safetensors"]
    assert json.loads((checkpoints["metric"] / "config.json").read_text())["max_depth"] == 20


def test_relative_depth_at_image_size_in_0_255(checkpoints: dict[str, Path]) -> None:
    estimator = da.DepthAnythingV2(checkpoints["relative"], input_size=FAST_INPUT)
    image = np.random.default_rng(1).integers(0, 256, (97, 203, 3), dtype=np.uint8)
    depth = estimator.estimate(frame_of(image), np.empty((0, 5)))
    assert estimator.unit == "relative255"
    assert depth.shape == (97, 203) and depth.dtype == np.float32
    assert np.isfinite(depth).all()
    assert depth.min() == 0.0 and depth.max() == pytest.approx(255.0)


def test_same_frame_twice_and_two_loads_give_identical_maps(checkpoints: dict[str, Path]) -> None:
    image = np.random.default_rng(2).integers(0, 256, (60, 80, 3), dtype=np.uint8)
    first = da.DepthAnythingV2(checkpoints["relative"], input_size=FAST_INPUT)
    second = da.DepthAnythingV2(checkpoints["relative"], input_size=FAST_INPUT)
    a = first.estimate(frame_of(image), np.empty((0, 5)))
    assert np.array_equal(a, first.estimate(frame_of(image), np.empty((0, 5))))
    assert np.array_equal(a, second.estimate(frame_of(image), np.empty((0, 5))))
    assert first.describe() == second.describe()


def test_disparity_is_inverted_so_nearer_pixels_are_smaller(checkpoints: dict[str, Path]) -> None:
    """Make the network say "the right edge is nearest" (disparity rising with x) and check the map."""
    import torch

    estimator = da.DepthAnythingV2(checkpoints["relative"], input_size=FAST_INPUT)

    def ramp_disparity(module: object, inputs: object, output: torch.Tensor) -> torch.Tensor:
        return torch.arange(output.shape[-1], dtype=output.dtype).expand_as(output).clone()

    estimator.model.head.register_forward_hook(ramp_disparity)
    image = np.zeros((50, 70, 3), np.uint8)
    depth = estimator.estimate(frame_of(image), np.empty((0, 5)))
    assert depth[:, 0] == pytest.approx(255.0)  # farthest: lowest disparity
    assert depth[:, -1] == pytest.approx(0.0, abs=1e-4)  # nearest: highest disparity
    assert (np.diff(depth, axis=1) < 0).all()


def test_model_input_keeps_aspect_with_sides_multiple_of_14_at_least_518(
    checkpoints: dict[str, Path],
) -> None:
    assert da.model_input_shape(1080, 1920) == (518, 924)
    assert da.model_input_shape(1920, 1080) == (924, 518)
    assert da.model_input_shape(240, 320) == (518, 686)
    assert da.model_input_shape(518, 518) == (518, 518)
    estimator = da.DepthAnythingV2(checkpoints["relative"])
    seen: list[tuple[int, ...]] = []
    estimator.model.register_forward_pre_hook(
        lambda module, args, kwargs: seen.append(kwargs["pixel_values"].shape), with_kwargs=True
    )
    estimator.estimate(frame_of(np.zeros((45, 80, 3), np.uint8)), np.empty((0, 5)))
    assert seen == [(1, 3, *da.model_input_shape(45, 80))]


def test_metric_checkpoint_gives_metres_below_max_depth(checkpoints: dict[str, Path]) -> None:
    estimator = da.DepthAnythingV2(checkpoints["metric"], input_size=FAST_INPUT)
    depth = estimator.estimate(frame_of(np.full((40, 60, 3), 128, np.uint8)), np.empty((0, 5)))
    assert estimator.unit == "m"
    assert depth.shape == (40, 60) and np.isfinite(depth).all()
    assert depth.min() > 0.0 and depth.max() <= 20.0
    described = estimator.describe()
    assert described["max_depth_m"] == 20.0 and described["conversion"] == "none-metres"


def _with_max_depth(folder: Path, target: Path, value: object) -> Path:
    """A copy of a checkpoint folder whose config.json says max_depth: value."""
    target.mkdir()
    for item in folder.iterdir():
        (target / item.name).write_bytes(item.read_bytes())
    config = json.loads((folder / "config.json").read_text())
    config["max_depth"] = value
    (target / "config.json").write_text(json.dumps(config))
    return target


def test_max_depth_as_float_or_null_is_normalised(checkpoints: dict[str, Path], tmp_path: Path) -> None:
    # Released config.json files write max_depth as 20, 20.0 or null; transformers accepts only int/null,
    # and a relative head multiplies by it. Each loads and gives the map its integer twin gives.
    image = frame_of(np.random.default_rng(3).integers(0, 255, (40, 60, 3), dtype=np.uint8))
    metric = da.DepthAnythingV2(checkpoints["metric"], input_size=FAST_INPUT).estimate(
        image, np.empty((0, 5))
    )
    as_float = _with_max_depth(checkpoints["metric"], tmp_path / "metric-float", 20.0)
    np.testing.assert_array_equal(
        da.DepthAnythingV2(as_float, input_size=FAST_INPUT).estimate(image, np.empty((0, 5))), metric
    )
    relative = da.DepthAnythingV2(checkpoints["relative"], input_size=FAST_INPUT).estimate(
        image, np.empty((0, 5))
    )
    as_null = _with_max_depth(checkpoints["relative"], tmp_path / "relative-null", None)
    np.testing.assert_array_equal(
        da.DepthAnythingV2(as_null, input_size=FAST_INPUT).estimate(image, np.empty((0, 5))), relative
    )


@pytest.mark.parametrize("value", [None, 0, "20", -1.0])
def test_metric_checkpoint_without_a_usable_max_depth_is_one_line(
    checkpoints: dict[str, Path], tmp_path: Path, value: object
) -> None:
    folder = _with_max_depth(checkpoints["metric"], tmp_path / "metric", value)
    with pytest.raises(InputError, match=r"config.json: a metric checkpoint needs max_depth") as error:
        da.DepthAnythingV2(folder, input_size=FAST_INPUT)
    assert "\n" not in str(error.value)


def test_the_default_checkpoint_is_the_papers_vit_b() -> None:
    assert da.DEFAULT_CHECKPOINT == "Depth-Anything-V2-Base-hf"
    assert "Depth-Anything-V2-Small-hf" in da.RELATIVE_CHECKPOINTS


def test_describe_names_the_checkpoint_its_hashes_and_the_conversion(checkpoints: dict[str, Path]) -> None:
    described = da.DepthAnythingV2(checkpoints["relative"]).describe()
    assert described["checkpoint"] == str(checkpoints["relative"])
    assert len(described["weights_sha256"]) == 64 and len(described["config_sha256"]) == 64
    assert described["unit"] == "relative255" and described["conversion"] == "inverted-minmax"
    assert described["input_size"] == 518
    json.dumps(described)


def test_inverted_minmax_flat_and_non_finite_pixels_are_nan() -> None:
    assert np.isnan(da.inverted_minmax(np.ones((3, 3), np.float32))).all()
    disparity = np.array([[1.0, np.nan], [3.0, np.inf]], np.float32)
    assert np.array_equal(
        da.inverted_minmax(disparity), np.array([[255.0, np.nan], [0.0, np.nan]], np.float32), equal_nan=True
    )


def test_found_by_name_in_grasp_models_dir(
    checkpoints: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_MODELS_DIR", str(checkpoints["relative"].parent))
    assert da.DepthAnythingV2("Depth-Anything-V2-Small-hf").folder == checkpoints["relative"]
    assert da.DepthAnythingV2("depth-anything/Depth-Anything-V2-Small-hf").folder == checkpoints["relative"]
    status = {s.model.split(" ")[0]: s for s in da.model_status()}
    assert set(status) == set(da.CHECKPOINTS)
    assert status["Depth-Anything-V2-Small-hf"].found == str(checkpoints["relative"])
    assert status["Depth-Anything-V2-Large-hf"].found is None
    assert status["Depth-Anything-V2-Large-hf"].fetch_command.startswith(
        "hf download depth-anything/Depth-Anything-V2-Large-hf --local-dir "
    )


def test_found_in_the_hugging_face_cache(
    checkpoints: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The hub cache layout: blobs, a snapshot of symlinks, refs/main naming the snapshot."""
    repo = tmp_path / "hub" / "models--depth-anything--Depth-Anything-V2-Small-hf"
    snapshot = repo / "snapshots" / "0123abcd"
    (repo / "blobs").mkdir(parents=True)
    snapshot.mkdir(parents=True)
    for source in checkpoints["relative"].iterdir():
        blob = repo / "blobs" / source.name.replace(".", "_")
        blob.write_bytes(source.read_bytes())
        (snapshot / source.name).symlink_to(blob)
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text("0123abcd")
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path / "empty"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    estimator = da.DepthAnythingV2("Depth-Anything-V2-Small-hf", input_size=FAST_INPUT)
    assert estimator.folder == snapshot
    assert estimator.estimate(frame_of(np.zeros((30, 40, 3), np.uint8)), np.empty((0, 5))).shape == (30, 40)


def one_line_error(model: object) -> str:
    with pytest.raises(InputError) as error:
        da.DepthAnythingV2(model)  # type: ignore[arg-type]
    assert "\n" not in str(error.value)
    return str(error.value)


def test_missing_folder_or_name_says_where_it_searched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path / "models"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    message = one_line_error("Depth-Anything-V2-Base-hf")
    assert str(tmp_path / "models" / "Depth-Anything-V2-Base-hf") in message
    assert str(tmp_path / "hub" / "models--depth-anything--Depth-Anything-V2-Base-hf") in message
    assert "hf download depth-anything/Depth-Anything-V2-Base-hf" in message
    assert str(tmp_path / "nowhere") in one_line_error(tmp_path / "nowhere")


def test_folder_without_weights_or_config(checkpoints: dict[str, Path], tmp_path: Path) -> None:
    config_only = tmp_path / "config_only"
    config_only.mkdir()
    (config_only / "config.json").write_text((checkpoints["relative"] / "config.json").read_text())
    assert "has no weights" in one_line_error(config_only)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "has no config.json" in one_line_error(empty)


def test_checkpoint_of_another_architecture(checkpoints: dict[str, Path], tmp_path: Path) -> None:
    from transformers import Dinov2Config, Dinov2Model

    dinov2 = tmp_path / "dinov2"
    Dinov2Model(
        Dinov2Config(hidden_size=32, num_hidden_layers=1, num_attention_heads=2, mlp_ratio=2)
    ).save_pretrained(dinov2)
    assert "model_type is 'dinov2', not 'depth_anything'" in one_line_error(dinov2)

    wider = tmp_path / "wider"  # weights of a wider model under the tiny model's config
    tiny_depth_anything(hidden_size=48).save_pretrained(wider)
    (wider / "config.json").write_text((checkpoints["relative"] / "config.json").read_text())
    assert "weights do not fit its config.json" in one_line_error(wider)

    foreign = tmp_path / "foreign"  # DINOv2 weights (no neck, no head) under a Depth Anything config
    Dinov2Model(
        Dinov2Config(hidden_size=32, num_hidden_layers=4, num_attention_heads=2, mlp_ratio=2)
    ).save_pretrained(foreign)
    (foreign / "config.json").write_text((checkpoints["relative"] / "config.json").read_text())
    assert "missing" in one_line_error(foreign)

    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "config.json").write_text((checkpoints["relative"] / "config.json").read_text())
    (garbage / "model.safetensors").write_bytes(b"not a safetensors file")
    assert "cannot load as a Depth Anything checkpoint" in one_line_error(garbage)


def test_frame_that_is_not_rgb_is_refused(checkpoints: dict[str, Path]) -> None:
    estimator = da.DepthAnythingV2(checkpoints["relative"])
    with pytest.raises(InputError, match="frame 7"):
        estimator.estimate(frame_of(np.zeros((20, 30), np.uint8), index=7), np.empty((0, 5)))


def test_importing_the_adapter_imports_no_torch() -> None:
    heavy = "{'torch', 'transformers'}"
    code = f"import sys, tracker.perception.depth_anything; print(sorted({heavy} & set(sys.modules)))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"
