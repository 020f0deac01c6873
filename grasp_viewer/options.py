"""Flag groups shared by several commands: tracker settings and perception providers.

A command declares a parameter typed `TrackerChoice` or `PerceptionChoice`; `expand_options` replaces
it in the signature Typer sees by the group's flags and hands the command the built object. So the
same flag means the same thing in `run`, `diff`, `replay` and `ablate`, and is documented once.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_viewer.providers import CAMERAS, DEPTHS, DETECTORS, MASKS, REIDS, PerceptionChoice
from tracker.config import TrackerConfig, preset
from tracker.errors import InputError

TRACKER_PANEL = "Tracker (preset and the paper's ablation switches)"
PERCEPTION_PANEL = "Perception (detections, depth, masks, ReID, camera) and its cache"


@dataclass(frozen=True)
class TrackerChoice:
    """The preset name, the resolved config and a variant name listing what differs from the preset."""

    preset_name: str
    config: TrackerConfig
    variant: str

    @property
    def run_name(self) -> str:
        return self.preset_name if not self.variant else f"{self.preset_name}__{self.variant}"


def _opt(flag: str, help_text: str, panel: str, **kwargs: Any) -> typer.models.OptionInfo:
    return typer.Option(flag, help=help_text, rich_help_panel=panel, **kwargs)


def _t(flag: str, help_text: str, **kwargs: Any) -> typer.models.OptionInfo:
    return _opt(flag, help_text, TRACKER_PANEL, **kwargs)


def _p(flag: str, help_text: str, **kwargs: Any) -> typer.models.OptionInfo:
    return _opt(flag, help_text, PERCEPTION_PANEL, **kwargs)


# name -> (annotation, default): the flags of each group, in --help order.
TRACKER_FLAGS: dict[str, tuple[Any, Any]] = {
    "preset": (
        Annotated[
            str,
            _t(
                "--preset", "Tracker preset: `grasptrack` (the paper) or `ocsort` (reference OC-SORT, exact)."
            ),
        ],
        "grasptrack",
    ),
    "association": (
        Annotated[
            str | None,
            _t(
                "--association",
                "Geometric cue of every stage: `iou2d` or `voxel` (voxel 3D IoU). (default: from preset)",
            ),
        ],
        None,
    ),
    "appearance": (
        Annotated[
            bool | None,
            _t(
                "--appearance/--no-appearance",
                "ReID term in stage 1 (DiffMOT weights 2.2 / 1.7). (default: from preset)",
            ),
        ],
        None,
    ),
    "danc": (
        Annotated[
            bool | None, _t("--danc/--no-danc", "Occlusion-scaled process noise. (default: from preset)")
        ],
        None,
    ),
    "docm": (
        Annotated[
            bool | None,
            _t("--docm/--no-docm", "Direction consistency in (u, v, depth). (default: from preset)"),
        ],
        None,
    ),
    "byte": (
        Annotated[
            bool | None,
            _t(
                "--byte/--no-byte",
                "BYTE stage for low-score detections (0.1 < score < det-thresh). (default: from preset)",
            ),
        ],
        None,
    ),
    "projection": (
        Annotated[
            str | None,
            _t("--projection", "Pixels back-projected into clouds: `mask` or `box`. (default: mask)"),
        ],
        None,
    ),
    "voxel_size": (
        Annotated[
            float | None,
            _t("--voxel-size", "Voxel edge in the depth unit (metres for metric depth). (default: 0.4)"),
        ],
        None,
    ),
    "occlusion_alpha": (
        Annotated[
            float | None,
            _t("--occlusion-alpha", "DANC: Q grows by 1 + alpha x occlusion score. (default: 3.0)"),
        ],
        None,
    ),
    "det_thresh": (
        Annotated[
            float | None,
            _t(
                "--det-thresh",
                "High-score threshold (score > it starts stage 1 and tracks), score units. (default: 0.6)",
            ),
        ],
        None,
    ),
    "iou_threshold": (
        Annotated[
            float | None, _t("--iou-threshold", "Gate on the geometric cue, IoU units. (default: 0.3)")
        ],
        None,
    ),
    "max_age": (
        Annotated[int | None, _t("--max-age", "Frames a track survives unmatched. (default: 30)")],
        None,
    ),
    "min_hits": (
        Annotated[
            int | None, _t("--min-hits", "Consecutive matches before a track is reported. (default: 3)")
        ],
        None,
    ),
    "settings": (
        Annotated[
            list[str] | None,
            _t(
                "--set",
                "Any other TrackerConfig field, FIELD=VALUE, "
                "repeatable (e.g. --set principal_point=box_center "
                "--set track_cloud=last_observed).",
            ),
        ],
        None,
    ),
}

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


def resolve_tracker(
    preset: str = "grasptrack",
    association: str | None = None,
    appearance: bool | None = None,
    danc: bool | None = None,
    docm: bool | None = None,
    byte: bool | None = None,
    projection: str | None = None,
    voxel_size: float | None = None,
    occlusion_alpha: float | None = None,
    det_thresh: float | None = None,
    iou_threshold: float | None = None,
    max_age: int | None = None,
    min_hits: int | None = None,
    settings: list[str] | None = None,
) -> TrackerChoice:
    """Apply the flags that were given to the preset; the variant names them (`association-iou2d`...)."""
    try:
        base = _preset(preset)
    except ValueError as error:
        raise InputError(str(error)) from None
    changes: dict[str, Any] = {
        "association": association,
        "appearance": appearance,
        "danc": danc,
        "docm": docm,
        "use_byte": byte,
        "projection": projection,
        "voxel_size": voxel_size,
        "occlusion_alpha": occlusion_alpha,
        "det_thresh": det_thresh,
        "iou_threshold": iou_threshold,
        "max_age": max_age,
        "min_hits": min_hits,
    }
    changes.update(_parse_settings(base, settings or []))
    given = {k: v for k, v in changes.items() if v is not None and getattr(base, k) != v}
    try:
        config = base.replace(**given)
    except (ValueError, TypeError) as error:
        raise InputError(f"tracker settings: {error}") from None
    variant = "_".join(f"{k.replace('_', '-')}-{_short(v)}" for k, v in sorted(given.items()))
    return TrackerChoice(preset, config, variant)


def _preset(name: str) -> TrackerConfig:
    return preset(name)


def _parse_settings(base: TrackerConfig, settings: list[str]) -> dict[str, Any]:
    """FIELD=VALUE strings to typed values, using the preset's value of each field for the type."""
    parsed: dict[str, Any] = {}
    fields = base.to_dict()
    for item in settings:
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in fields:
            known = ", ".join(sorted(fields))
            raise InputError(f"--set {item!r}: expected FIELD=VALUE with FIELD one of {known}")
        current = fields[name]
        try:
            if isinstance(current, bool):
                if text.lower() not in ("true", "false", "on", "off", "1", "0"):
                    raise ValueError(text)
                value: Any = text.lower() in ("true", "on", "1")
            elif isinstance(current, int):
                value = int(text)
            elif current is None:  # voxel_size: float, or None for the depth unit's default
                value = None if text.lower() == "none" else float(text)
            elif isinstance(current, float):
                value = float(text)
            else:
                value = text
        except ValueError:
            raise InputError(f"--set {item!r}: {text!r} is not a valid {type(current).__name__}") from None
        parsed[name] = value
    return parsed


def _short(value: object) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    return f"{value:g}" if isinstance(value, float) else str(value)


def perception_choice(
    intrinsics: str | None = None, depth_model: str | None = None, **values: Any
) -> PerceptionChoice:
    parsed = None
    if intrinsics is not None:
        try:
            parsed = tuple(float(v) for v in intrinsics.split(","))
        except ValueError:
            parsed = ()
        if len(parsed) != 4:
            raise InputError(f"--intrinsics {intrinsics!r}: expected FX,FY,CX,CY (four numbers, pixels)")
    model = (
        None if depth_model is None else (Path(depth_model) if Path(depth_model).exists() else depth_model)
    )
    return PerceptionChoice(intrinsics=parsed, depth_model=model, **values)  # type: ignore[arg-type]


GROUPS: dict[type, tuple[dict[str, tuple[Any, Any]], Callable[..., Any]]] = {
    TrackerChoice: (TRACKER_FLAGS, resolve_tracker),
    PerceptionChoice: (PERCEPTION_FLAGS, perception_choice),
}


def expand_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Replace parameters annotated TrackerChoice / PerceptionChoice by their flag groups (see module doc).

    The group parameters must be keyword-only (after `*`), so their flags can follow the command's own.
    """
    signature = inspect.signature(command, eval_str=True)
    expanded: list[inspect.Parameter] = []
    groups: dict[str, tuple[list[str], Callable[..., Any]]] = {}
    for parameter in signature.parameters.values():
        group = GROUPS.get(parameter.annotation)
        if group is None:
            expanded.append(parameter)
            continue
        flags, build = group
        groups[parameter.name] = (list(flags), build)
        expanded.extend(
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=annotation, default=default)
            for name, (annotation, default) in flags.items()
        )

    @functools.wraps(command)
    def wrapper(**values: Any) -> Any:
        for name, (flag_names, build) in groups.items():
            values[name] = build(**{flag: values.pop(flag) for flag in flag_names})
        return command(**values)

    # Typer reads the signature and the type hints; both must describe the expanded flags, evaluated
    # (the command's module may use string annotations that do not resolve from here).
    wrapper.__signature__ = signature.replace(parameters=expanded)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in expanded}
    return wrapper
