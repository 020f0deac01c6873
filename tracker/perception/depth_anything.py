"""Depth Anything V2 through `transformers`, from local checkpoint folders only (nothing is downloaded).

Checkpoints are the Hugging Face conversions `depth-anything/Depth-Anything-V2-{Small,Base,Large}-hf`
(relative depth) and `depth-anything/Depth-Anything-V2-Metric-{Indoor,Outdoor}-{Small,Base,Large}-hf`
(metric: Hypersim, max_depth 20 m; Virtual KITTI 2, max_depth 80 m). A checkpoint is a folder with
config.json and model.safetensors (or pytorch_model.bin), given as a path or found by name in
$GRASP_MODELS_DIR, ~/.cache/grasp-viewer/models and the local Hugging Face cache, in that order.

Preprocessing is done here in numpy/OpenCV, as the original repository's `infer_image` does it (the
transformers image processor is not used: it picks whichever side's scale is nearer 1, which upscales
small images differently, and it is slower): RGB / 255; resize keeping the aspect ratio so that both
sides are at least `input_size` (518) and multiples of the patch size 14 (rounded to the nearest multiple,
rounded up where that would fall below 518), bicubic; ImageNet mean/std. The prediction is resized back
to the image size bilinearly with aligned corners, as the original does.

Units. Metric checkpoints predict metres (unit "m"). Relative checkpoints predict affine-invariant inverse
depth (disparity: larger = nearer); it is turned into the project's convention (larger = farther) by the
conversion named "inverted-minmax": depth = 255 * (max - disparity) / (max - min) per frame, unit
"relative255", so the nearest pixel is 0 and the farthest 255. There is deliberately no mode that keeps
the disparity orientation: the DepthEstimator contract says larger is farther, and a map that breaks it
would silently flip every depth cue. A frame whose disparity is flat orders nothing and comes back NaN.
"""

from __future__ import annotations

import hashlib
import json
import math
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker.depth_units import DepthUnit
from tracker.errors import InputError, first_line
from tracker.io.sequence import FrameContext
from tracker.perception.base import ModelStatus
from tracker.perception.torch_runtime import (
    USER_CACHE_DIR,
    Precision,
    compute_dtype,
    file_sha256,
    hf_cache_file,
    import_torch,
    inference,
    model_search_dirs,
    torch_device,
)

HF_ORG = "depth-anything"
RELATIVE_CHECKPOINTS = tuple(f"Depth-Anything-V2-{size}-hf" for size in ("Small", "Base", "Large"))
METRIC_CHECKPOINTS = tuple(
    f"Depth-Anything-V2-Metric-{scene}-{size}-hf"
    for scene in ("Indoor", "Outdoor")
    for size in ("Small", "Base", "Large")
)
CHECKPOINTS = RELATIVE_CHECKPOINTS + METRIC_CHECKPOINTS
DEFAULT_CHECKPOINT = "Depth-Anything-V2-Base-hf"
"""ViT-B relative depth, the model the paper uses ("the pretrained ViT-B Depth Anything v2"); ViT-S
(`Depth-Anything-V2-Small-hf`) and ViT-L stay selectable by name or folder."""

INPUT_SIZE = 518
"""The shorter model-input side the checkpoints were trained at, in pixels."""
RELATIVE_CONVERSION = "inverted-minmax"
WEIGHT_FILES = ("model.safetensors", "pytorch_model.bin")

_IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
_IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)


def fetch_command(name: str) -> str:
    return f"hf download {HF_ORG}/{name} --local-dir {USER_CACHE_DIR / name}"


def find_checkpoint(name: str) -> tuple[tuple[str, ...], Path | None]:
    """Every folder a named checkpoint is looked for in, and the first that has a config.json (or None)."""
    candidates = [directory / name for directory in model_search_dirs()]
    repo_dir, cached_config = hf_cache_file(f"{HF_ORG}/{name}", "config.json")
    found = next((folder for folder in candidates if (folder / "config.json").is_file()), None)
    if found is None and cached_config is not None:
        found = cached_config.parent
    return tuple(str(p) for p in [*candidates, repo_dir]), found


def resolve_checkpoint(model: str | Path) -> Path:
    """The checkpoint folder for a folder path, a checkpoint name or a `depth-anything/<name>` repo id."""
    path = Path(model).expanduser()
    if path.is_dir():
        return path
    name = str(model).removeprefix(f"{HF_ORG}/")
    if name not in CHECKPOINTS and (isinstance(model, Path) or "/" in name or path.exists()):
        raise InputError(f"Depth Anything checkpoint folder {path} does not exist or is not a folder")
    if name not in CHECKPOINTS:
        raise InputError(
            f"Depth Anything checkpoint {model}: no such folder, and not a known checkpoint name "
            f"({', '.join(CHECKPOINTS)})"
        )
    searched, found = find_checkpoint(name)
    if found is None:
        raise InputError(
            f"Depth Anything checkpoint {name} not found (searched {', '.join(searched)}); "
            f"get it with: {fetch_command(name)}"
        )
    return found


def model_input_shape(
    height: int, width: int, input_size: int = INPUT_SIZE, multiple: int = 14
) -> tuple[int, int]:
    """(height, width) the network sees: the original `lower_bound` resize, aspect kept, both sides at
    least input_size and multiples of `multiple`."""
    scale = max(input_size / height, input_size / width)

    def fit(side: float) -> int:
        rounded = round(side / multiple) * multiple
        return rounded if rounded >= input_size else math.ceil(side / multiple) * multiple

    return fit(height * scale), fit(width * scale)


def preprocess(image: np.ndarray, input_size: int = INPUT_SIZE, multiple: int = 14) -> np.ndarray:
    """(1, 3, h, w) float32 network input for an RGB uint8 image."""
    height, width = model_input_shape(image.shape[0], image.shape[1], input_size, multiple)
    scaled = cv2.resize(image.astype(np.float32) / 255.0, (width, height), interpolation=cv2.INTER_CUBIC)
    normalised = (scaled - _IMAGENET_MEAN) / _IMAGENET_STD
    return np.ascontiguousarray(normalised.transpose(2, 0, 1)[None], dtype=np.float32)


def inverted_minmax(disparity: np.ndarray) -> np.ndarray:
    """Relative depth in [0, 255], larger = farther: 255 * (max - disparity) / (max - min) over the finite
    pixels of the frame; non-finite pixels, or every pixel of a flat map, are NaN."""
    valid = np.isfinite(disparity)
    depth = np.full(disparity.shape, np.nan, np.float32)
    if not valid.any():
        return depth
    values = disparity[valid].astype(np.float64)
    low, high = values.min(), values.max()
    if high <= low:
        return depth
    depth[valid] = (high - values) * (255.0 / (high - low))
    return depth


def _rgb_image(frame: FrameContext) -> np.ndarray:
    image = frame.image
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or min(image.shape[:2]) == 0:
        raise InputError(
            f"frame {frame.index}: depth needs an RGB uint8 (H, W, 3) image, got {image.dtype} {image.shape}"
        )
    return image


def _read_config(folder: Path) -> dict[str, Any]:
    config_path = folder / "config.json"
    if not config_path.is_file():
        raise InputError(f"Depth Anything checkpoint folder {folder} has no config.json")
    try:
        config = json.loads(config_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{config_path}: not a readable JSON config ({error})") from None
    if not isinstance(config, dict) or config.get("model_type") != "depth_anything":
        found = config.get("model_type") if isinstance(config, dict) else type(config).__name__
        raise InputError(f"{config_path}: model_type is {found!r}, not 'depth_anything'")
    return config


def _max_depth_m(config: dict[str, Any], config_path: Path, metric: bool) -> float | None:
    """A metric checkpoint's max_depth in metres (its head's sigmoid is scaled by it); None for relative.

    Released config.json files write it as an integer, a float (20.0) or null (relative checkpoints);
    transformers accepts only an integer or null, and a relative head multiplies by it too, so the
    model is always loaded with max_depth 1 and metric outputs are scaled here: the same arithmetic.
    """
    if not metric:
        return None
    value = config.get("max_depth")
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise InputError(f"{config_path}: a metric checkpoint needs max_depth in metres (> 0), got {value!r}")
    return float(value)


def _weights_file(folder: Path) -> Path:
    found = next((folder / name for name in WEIGHT_FILES if (folder / name).is_file()), None)
    if found is None:
        raise InputError(
            f"Depth Anything checkpoint folder {folder} has no weights ({' or '.join(WEIGHT_FILES)})"
        )
    return found


def _load_model(folder: Path, config: dict[str, Any], device: Any) -> Any:
    """DepthAnythingForDepthEstimation from the folder, float32, in eval mode; every tensor of the model must
    come from the weights file with its shape (transformers would otherwise initialise the rest randomly)."""
    torch = import_torch()
    try:
        import transformers
        from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation
    except ImportError:
        raise InputError("Depth Anything needs transformers: pip install transformers safetensors") from None
    logging = transformers.utils.logging
    verbosity, bars = logging.get_verbosity(), logging.is_progress_bar_enabled()
    logging.set_verbosity_error()  # its load report and progress bars are noise; problems are raised below
    logging.disable_progress_bar()
    try:
        # max_depth 1: see _max_depth_m, the checkpoint's own value is applied to the output.
        model_config = DepthAnythingConfig.from_dict({**config, "max_depth": 1})
        model, info = DepthAnythingForDepthEstimation.from_pretrained(
            folder,
            config=model_config,
            local_files_only=True,
            output_loading_info=True,
            ignore_mismatched_sizes=True,
            dtype=torch.float32,
        )
    except Exception as error:  # safetensors, torch and transformers each raise their own types for bad files
        reason = first_line(error)
        raise InputError(f"{folder}: cannot load as a Depth Anything checkpoint ({reason})") from None
    finally:
        logging.set_verbosity(verbosity)
        if bars:
            logging.enable_progress_bar()
    problems = [
        f"{len(keys)} {what} (e.g. {next(iter(sorted(map(str, keys))))})"
        for what, keys in (
            ("missing", info["missing_keys"]),
            ("unexpected", info["unexpected_keys"]),
            ("of another shape", info["mismatched_keys"]),
        )
        if keys
    ]
    if problems:
        raise InputError(f"{folder}: weights do not fit its config.json: tensors {'; '.join(problems)}")
    return model.to(device).eval()


class DepthAnythingV2:
    """Depth maps from a Depth Anything V2 checkpoint, at the image size.

    model: a checkpoint folder, a checkpoint name (CHECKPOINTS) or its `depth-anything/<name>` repo id.
    input_size: shorter network-input side in pixels (518, the trained size; larger is slower, not better).
    device: torch device, "cpu" (default), "cuda" or "cuda:N".
    precision: "auto" (float16 autocast on CUDA, float32 on the CPU), "float32", "float16", "bfloat16".
        Half precision changes the map slightly (test_perception_gpu.py states by how much).
    threads: CPU threads for torch (default: the usable cores).
    unit: "m" for metric checkpoints, "relative255" for relative ones (see the module: inverted-minmax).
    """

    uses_detections = False

    def __init__(
        self,
        model: str | Path = DEFAULT_CHECKPOINT,
        *,
        input_size: int = INPUT_SIZE,
        device: str = "cpu",
        precision: Precision = "auto",
        threads: int | None = None,
    ) -> None:
        if not isinstance(input_size, int) or input_size < 14:
            raise InputError(
                f"Depth Anything input size must be an integer of at least 14 pixels, got {input_size}"
            )
        self.folder = resolve_checkpoint(model)
        self._config = _read_config(self.folder)
        self.weights = _weights_file(self.folder)
        self.metric = self._config.get("depth_estimation_type", "relative") == "metric"
        self.max_depth_m = _max_depth_m(self._config, self.folder / "config.json", self.metric)
        self.unit: DepthUnit = "m" if self.metric else "relative255"
        self.input_size = input_size
        self.patch_size = int(self._config.get("patch_size", 14))
        self.device = torch_device(device, threads)
        self.dtype = compute_dtype(self.device, precision)
        self.model = _load_model(self.folder, self._config, self.device)

    @cached_property
    def _hashes(self) -> tuple[str, str]:
        config_sha = hashlib.sha256((self.folder / "config.json").read_bytes()).hexdigest()
        return config_sha, file_sha256(self.weights)

    def describe(self) -> dict[str, Any]:
        config_sha, weights_sha = self._hashes
        return {
            "kind": "depth-anything-v2",
            "checkpoint": str(self.folder),
            "config_sha256": config_sha,
            "weights": self.weights.name,
            "weights_sha256": weights_sha,
            "depth_estimation_type": "metric" if self.metric else "relative",
            "max_depth_m": self.max_depth_m,
            "input_size": self.input_size,
            "resize": f"keep-aspect-lower-bound-x{self.patch_size}-bicubic",
            "normalise": "imagenet-mean-std",
            "output_resize": "bilinear-align-corners",
            "unit": self.unit,
            "conversion": "none-metres" if self.metric else RELATIVE_CONVERSION,
            "device": str(self.device),
            **({} if self.dtype == "float32" else {"precision": f"autocast-{self.dtype}"}),
        }

    def predict_raw(self, image: np.ndarray) -> np.ndarray:
        """The network's (H, W) float32 output at the image size: metres, or disparity (larger = nearer)."""
        torch = import_torch()
        height, width = image.shape[:2]
        pixels = torch.from_numpy(preprocess(image, self.input_size, self.patch_size)).to(self.device)
        with inference(self.device, self.dtype):
            predicted = self.model(pixel_values=pixels).predicted_depth.float()
        with torch.inference_mode():
            full = torch.nn.functional.interpolate(
                predicted[:, None], (height, width), mode="bilinear", align_corners=True
            )
        raw = full[0, 0].float().cpu().numpy()
        return raw * np.float32(self.max_depth_m) if self.max_depth_m is not None else raw

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        raw = self.predict_raw(_rgb_image(frame))
        if not self.metric:
            return inverted_minmax(raw)
        return np.where(np.isfinite(raw) & (raw > 0), raw, np.nan).astype(np.float32)


def model_status() -> list[ModelStatus]:
    """Every Depth Anything V2 checkpoint `grasp-viewer models` reports, with where it was looked for."""
    statuses = []
    for name in CHECKPOINTS:
        searched, found = find_checkpoint(name)
        kind = "relative depth, default" if name == DEFAULT_CHECKPOINT else "relative depth"
        if name in METRIC_CHECKPOINTS:
            kind = (
                "metric, indoor (Hypersim, max 20 m)"
                if "Indoor" in name
                else "metric, outdoor (VKITTI 2, max 80 m)"
            )
        statuses.append(
            ModelStatus(
                adapter="--depth depth-anything",
                model=f"{name} ({kind})",
                searched=searched,
                found=None if found is None else str(found),
                fetch_command=fetch_command(name),
            )
        )
    return statuses
