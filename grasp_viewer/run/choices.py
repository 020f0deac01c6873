"""What a run is asked to be, as plain data: the tracker (a preset and the config the flags made of it),
the perception (which provider for each input, and their files), and the options every tracking command
shares. The flags (grasp_viewer.flags) build these from the command line; the run service, the diff and
the studies take them, and a recording keeps them as JSON so that `replay --rerun-tracker` can rebuild
a run's inputs.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grasp_viewer.run.config_fields import short
from tracker.config import TrackerConfig, preset
from tracker.depth_units import DepthUnit
from tracker.metrics import Benchmark

DEFAULT_PRESET = "grasptrack"
"""The preset the tracker flags change unless --preset names another."""

DETECTORS = ("auto", "synthetic", "file", "public", "yolox")
DEPTHS = (
    "auto",
    "synthetic",
    "synthetic-mono",
    "depth-anything",
    "box-height",
    "ground-plane",
    "precomputed",
    "none",
)
MASKS = ("auto", "synthetic", "efficienttam", "grabcut", "box", "precomputed", "none")
REIDS = ("auto", "synthetic", "onnx", "precomputed", "none")
CAMERAS = ("auto", "sequence", "fov", "ucmc", "explicit")


@dataclass(frozen=True)
class PerceptionChoice:
    """Everything the perception flags say (paths may be None where a default applies)."""

    detector: str = "auto"
    detections: Path | None = None
    detector_model: Path | None = None
    detector_min_score: float | None = None
    depth: str = "auto"
    depth_model: Path | None = None
    depth_dir: Path | None = None
    depth_unit: DepthUnit = "m"
    """Checked by the precomputed depth provider, the one that reads it."""
    person_height_m: float = 1.7
    depth_noise: float = 1.0
    """Level of the monocular-depth effects of --depth synthetic-mono (0 = none, 1 = default)."""
    masks: str = "auto"
    masks_model: Path | None = None
    masks_dir: Path | None = None
    reid: str = "auto"
    reid_model: Path | None = None
    reid_file: Path | None = None
    camera: str = "auto"
    camera_file: Path | None = None
    fov_deg: float = 60.0
    intrinsics: tuple[float, float, float, float] | None = None
    cache_dir: Path | None = None
    recompute: bool = False
    no_cache: bool = False

    def to_json(self) -> dict[str, Any]:
        """The choice as JSON values (paths as strings), so that a recording can name its inputs."""
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_json(cls, values: Mapping[str, Any]) -> PerceptionChoice:
        """The choice to_json() gave (paths and the intrinsics' tuple back); unknown keys are left out."""
        hints = typing.get_type_hints(cls)
        known: dict[str, Any] = {}
        for name in (f.name for f in dataclasses.fields(cls)):
            if name not in values:
                continue
            value = values[name]
            if value is not None and Path in typing.get_args(hints[name]):
                value = Path(value)
            elif name == "intrinsics" and value is not None:
                value = tuple(value)
            known[name] = value
        return cls(**known)


@dataclass(frozen=True)
class TrackerChoice:
    """A preset and the config the tracker flags made of it."""

    preset_name: str
    config: TrackerConfig

    @property
    def changes(self) -> dict[str, Any]:
        """The fields where the config differs from the preset, with their values."""
        reference = preset(self.preset_name).to_dict()
        return {k: v for k, v in self.config.to_dict().items() if reference[k] != v}

    @property
    def variant(self) -> str:
        """What differs from the preset, as a name: `association-iou2d_voxel-size-0.5` ("" for none)."""
        return "_".join(f"{k.replace('_', '-')}-{short(v)}" for k, v in sorted(self.changes.items()))

    @property
    def run_name(self) -> str:
        return self.preset_name if not self.variant else f"{self.preset_name}__{self.variant}"

    def with_changes(self, **changes: Any) -> TrackerChoice:
        return TrackerChoice(self.preset_name, self.config.replace(**changes))


@dataclass(frozen=True)
class RunOptions:
    """The flags of every command that tracks sequences, besides the tracker's and perception's."""

    frames: int | None = None
    seed: int | None = None
    benchmark: Benchmark | None = None
    progress: bool = True
