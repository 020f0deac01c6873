"""Tracker settings from command-line flags: a preset plus the paper's ablation switches.

Shared by `run`, `diff`, `replay --rerun-tracker` and `ablate`, so that the same flag means the same
thing everywhere and every deviation from a preset is named in the run's variant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import typer

from tracker.config import TrackerConfig, preset
from tracker.errors import InputError

PresetOption = Annotated[
    str,
    typer.Option(
        "--preset", help="Tracker preset: `grasptrack` (the paper) or `ocsort` (reference OC-SORT)."
    ),
]
AssociationOption = Annotated[
    str | None,
    typer.Option(
        "--association", help="Geometric cue of every stage: `iou2d` or `voxel` [default: from preset]."
    ),
]
AppearanceOption = Annotated[
    bool | None,
    typer.Option(
        "--appearance/--no-appearance", help="ReID appearance term in stage 1 [default: from preset]."
    ),
]
DancOption = Annotated[
    bool | None,
    typer.Option("--danc/--no-danc", help="Occlusion-scaled Kalman process noise [default: from preset]."),
]
DocmOption = Annotated[
    bool | None,
    typer.Option("--docm/--no-docm", help="3D (u, v, depth) direction consistency [default: from preset]."),
]
ByteOption = Annotated[
    bool | None,
    typer.Option("--byte/--no-byte", help="BYTE stage for low-score detections [default: from preset]."),
]
ProjectionOption = Annotated[
    str | None,
    typer.Option("--projection", help="Pixels back-projected into clouds: `mask` or `box` [default: mask]."),
]
VoxelSizeOption = Annotated[
    float | None,
    typer.Option(
        "--voxel-size", help="Voxel edge, in the depth unit (metres for metric depth) [default: 0.4]."
    ),
]
VoxelGridOption = Annotated[
    str | None,
    typer.Option(
        "--voxel-grid",
        help="Voxel grid anchor: `pair` (min corner of both clouds) or `global` [default: pair].",
    ),
]
AlphaOption = Annotated[
    float | None,
    typer.Option("--occlusion-alpha", help="DANC: Q is scaled by 1 + alpha * occlusion [default: 3.0]."),
]
DetThreshOption = Annotated[
    float | None,
    typer.Option("--det-thresh", help="High-score threshold (strict >), score units [default: 0.6]."),
]
IouThreshOption = Annotated[
    float | None,
    typer.Option("--iou-threshold", help="Gate on the geometric cue, IoU units [default: 0.3]."),
]
MaxAgeOption = Annotated[
    int | None, typer.Option("--max-age", help="Frames a track survives unmatched [default: 30].")
]
MinHitsOption = Annotated[
    int | None,
    typer.Option("--min-hits", help="Consecutive matches before a track is reported [default: 3]."),
]


@dataclass(frozen=True)
class TrackerChoice:
    """The preset name, the resolved config and a variant name listing what differs from the preset."""

    preset_name: str
    config: TrackerConfig
    variant: str

    @property
    def run_name(self) -> str:
        return self.preset_name if not self.variant else f"{self.preset_name}__{self.variant}"


def resolve_tracker(
    preset_name: str,
    association: str | None = None,
    appearance: bool | None = None,
    danc: bool | None = None,
    docm: bool | None = None,
    byte: bool | None = None,
    projection: str | None = None,
    voxel_size: float | None = None,
    voxel_grid: str | None = None,
    occlusion_alpha: float | None = None,
    det_thresh: float | None = None,
    iou_threshold: float | None = None,
    max_age: int | None = None,
    min_hits: int | None = None,
) -> TrackerChoice:
    """Apply the flags that were given to the preset; the variant names them (`association-iou2d`...)."""
    try:
        base = preset(preset_name)
    except ValueError as error:
        raise InputError(str(error)) from None
    changes = {
        "association": association,
        "appearance": appearance,
        "danc": danc,
        "docm": docm,
        "use_byte": byte,
        "projection": projection,
        "voxel_size": voxel_size,
        "voxel_grid": voxel_grid,
        "occlusion_alpha": occlusion_alpha,
        "det_thresh": det_thresh,
        "iou_threshold": iou_threshold,
        "max_age": max_age,
        "min_hits": min_hits,
    }
    given = {k: v for k, v in changes.items() if v is not None and getattr(base, k) != v}
    try:
        config = base.replace(**given)
    except ValueError as error:
        raise InputError(f"tracker settings: {error}") from None
    variant = "_".join(f"{k.replace('_', '-')}-{_short(v)}" for k, v in sorted(given.items()))
    return TrackerChoice(preset_name, config, variant)


def _short(value: object) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    return f"{value:g}" if isinstance(value, float) else str(value)
