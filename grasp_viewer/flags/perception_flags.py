"""The perception flags (`--detector`, `--depth`, `--masks`, `--reid`, `--camera`, their models and files,
the cache), shared by every command that runs the tracker, and the PerceptionChoice they make."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_viewer.run.choices import CAMERAS, DEPTHS, DETECTORS, MASKS, REIDS, PerceptionChoice
from tracker.errors import InputError
from tracker.perception.intrinsics import fov_range_error

PERCEPTION_PANEL = "Perception (detections, depth, masks, ReID, camera) and its cache"


def _p(flag: str, help_text: str, **kwargs: Any) -> typer.models.OptionInfo:
    return typer.Option(flag, help=help_text, rich_help_panel=PERCEPTION_PANEL, **kwargs)


PERCEPTION_FLAGS: dict[str, tuple[Any, Any]] = {
    "detector": (
        Annotated[
            str,
            _p(
                "--detector",
                f"Detections: {', '.join(DETECTORS)} (`public` = the "
                "sequence's det/det.txt; auto: synthetic on scenarios, --detections if "
                "given, else public).",
            ),
        ],
        "auto",
    ),
    "detections": (
        Annotated[
            Path | None, _p("--detections", "A MOT det file (5-, 7- or 10-column) to use as detections.")
        ],
        None,
    ),
    "detector_model": (
        Annotated[
            Path | None, _p("--detector-model", "YOLOX ONNX model file (e.g. yolox_nano_416x416.onnx).")
        ],
        None,
    ),
    "detector_min_score": (
        Annotated[
            float | None,
            _p(
                "--detector-min-score",
                "Drop file detections below this score (score units). (default: keep all)",
            ),
        ],
        None,
    ),
    "depth": (
        Annotated[
            str,
            _p(
                "--depth",
                f"Depth maps: {', '.join(DEPTHS)} (box-height and ground-plane "
                "are geometric priors, not measurements).",
            ),
        ],
        "auto",
    ),
    "depth_model": (
        Annotated[
            str | None,
            _p(
                "--depth-model",
                "Depth Anything V2 checkpoint: a local folder or a Hugging Face name in the local cache.",
            ),
        ],
        None,
    ),
    "depth_dir": (
        Annotated[
            Path | None,
            _p(
                "--depth-dir",
                "Folder of precomputed depth maps (16-bit PNG in mm, or .npy in the --depth-unit).",
            ),
        ],
        None,
    ),
    "depth_unit": (
        Annotated[str, _p("--depth-unit", "Unit of precomputed depth: `m` or `relative255`.")],
        "m",
    ),
    "person_height_m": (
        Annotated[float, _p("--person-height", "Assumed person height for the box-height prior, metres.")],
        1.7,
    ),
    "depth_noise": (
        Annotated[
            float,
            _p(
                "--depth-noise",
                "Monocular-depth level of --depth synthetic-mono: 0 = exact inverse depth scaled to "
                "[0, 255], 1 = the default effects (boundary blur 1.5 px, 5 % smooth error, drifting "
                "response curve), 4 = clearly broken; every effect scales with it.",
            ),
        ],
        1.0,
    ),
    "masks": (Annotated[str, _p("--masks", f"Instance masks: {', '.join(MASKS)}.")], "auto"),
    "masks_model": (Annotated[Path | None, _p("--masks-model", "EfficientTAM checkpoint (.pt).")], None),
    "masks_dir": (Annotated[Path | None, _p("--masks-dir", "Folder of precomputed masks.")], None),
    "reid": (Annotated[str, _p("--reid", f"Appearance embeddings: {', '.join(REIDS)}.")], "auto"),
    "reid_model": (
        Annotated[Path | None, _p("--reid-model", "ReID ONNX model file (e.g. osnet_x0_25_msmt17.onnx).")],
        None,
    ),
    "reid_file": (Annotated[Path | None, _p("--reid-file", "Precomputed embeddings file.")], None),
    "camera": (
        Annotated[
            str,
            _p(
                "--camera",
                f"Intrinsics: {', '.join(CAMERAS)} (auto: the sequence's "
                "own, else --camera-file, --intrinsics, else the field of view).",
            ),
        ],
        "auto",
    ),
    "camera_file": (
        Annotated[
            Path | None, _p("--camera-file", "UCMCTrack camera file (intrinsics and the ground plane).")
        ],
        None,
    ),
    "fov_deg": (Annotated[float, _p("--fov", "Horizontal field of view for --camera fov, degrees.")], 60.0),
    "intrinsics": (Annotated[str | None, _p("--intrinsics", "Explicit FX,FY,CX,CY in pixels.")], None),
    "cache_dir": (
        Annotated[
            Path | None,
            _p(
                "--cache-dir",
                "Perception cache folder. [default: $GRASP_CACHE_DIR or ~/.cache/grasp-viewer/perception]",
            ),
        ],
        None,
    ),
    "recompute": (Annotated[bool, _p("--recompute", "Recompute perception even where it is cached.")], False),
    "no_cache": (Annotated[bool, _p("--no-cache", "Neither read nor write the perception cache.")], False),
}


def _check_numbers(values: dict[str, Any]) -> None:
    """InputError naming the flag for a number that cannot mean anything (NaN, infinite, out of range)."""
    score = values.get("detector_min_score")
    if score is not None and not math.isfinite(score):
        raise InputError(f"--detector-min-score {score:g}: a score threshold must be a finite number")
    fov = values.get("fov_deg", 60.0)
    problem = fov_range_error(fov)  # the camera's own rule, so both say the same
    if problem is not None:
        raise InputError(f"--fov {fov:g}: {problem}")
    height = values.get("person_height_m", 1.7)
    if not (math.isfinite(height) and height > 0):
        raise InputError(f"--person-height {height:g}: a height must be a positive finite number of metres")


def perception_choice(
    intrinsics: str | None = None, depth_model: str | None = None, **values: Any
) -> PerceptionChoice:
    """The PerceptionChoice of the flags' values; --intrinsics is parsed here, --depth-model is a path
    when such a file or folder exists, else a checkpoint name."""
    camera = None
    if intrinsics is not None:
        try:
            fx, fy, cx, cy = (float(v) for v in intrinsics.split(","))
        except ValueError:
            raise InputError(
                f"--intrinsics {intrinsics!r}: expected FX,FY,CX,CY (four numbers, pixels)"
            ) from None
        if not all(math.isfinite(v) for v in (fx, fy, cx, cy)) or fx <= 0 or fy <= 0:
            raise InputError(
                f"--intrinsics {intrinsics!r}: focal lengths must be positive and every value finite"
            )
        camera = (fx, fy, cx, cy)
    _check_numbers(values)
    model = (
        None if depth_model is None else (Path(depth_model) if Path(depth_model).exists() else depth_model)
    )
    return PerceptionChoice(intrinsics=camera, depth_model=model, **values)
