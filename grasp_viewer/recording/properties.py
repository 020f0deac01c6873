"""What a recording says about itself, as Rerun recording properties: the tool and layout version, how its
data is stored (mode, depth unit and encoding, voxel edge), exact JSON copies of the config, sequence and
camera for replay, the versions that wrote it, and the caller's own properties (log_property)."""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from importlib import metadata
from typing import Any

import numpy as np
import rerun as rr

from grasp_viewer.recording.images import DepthStorage
from grasp_viewer.recording.layout import (
    DEPTH_STORAGE_SCALE,
    LAYOUT_VERSION,
    RESERVED_PROPERTIES,
    TOOL,
    UNMATCHED_DETECTION_ID,
)
from grasp_viewer.recording.scene_geometry import COVARIANCE_SIGMAS
from tracker.config import TrackerConfig
from tracker.depth_units import DepthUnit
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.voxel_edge import describe_rule


@dataclass(frozen=True)
class StoredAs:
    """How a recording stores its data: what the reader needs to decode it."""

    mode: str
    depth_unit: DepthUnit
    depth_storage: DepthStorage
    jpeg_quality: int
    mask_stride: int = 1
    """Masks are stored on every mask_stride-th pixel (compact mode at more than DISPLAY_WIDTH)."""
    display_clouds: bool = False
    """Clouds are display clouds (every k-th point, compact.py), not every point."""


def log_recording_properties(
    rec: rr.RecordingStream,
    sequence_info: SequenceInfo,
    camera_model: Camera | None,
    stored: StoredAs,
    config: Mapping[str, Any],
    source: str,
    extra: dict[str, Any],
) -> None:
    """The writer's own properties, once before the first frame; `extra` becomes the "run" property."""
    sequence = {**asdict(sequence_info), "source": source}
    fixed = TrackerConfig.from_dict(dict(config))
    camera = None if camera_model is None else asdict(camera_model)
    stride = stored.depth_storage.stride(sequence_info.width)
    rec.send_recording_name(f"{sequence_info.name} ({stored.mode})")
    rec.send_property(
        "grasp_viewer",
        rr.AnyValues(
            tool=TOOL,
            layout_version=LAYOUT_VERSION,
            mode=stored.mode,
            depth_unit=stored.depth_unit,
            # The fixed voxel edge, in the depth's unit (NaN: chosen per frame, in the summary; the rule
            # in words beside it).
            voxel_size=math.nan if fixed.voxel_size is None else fixed.voxel_size,
            voxel_rule=describe_rule(fixed, stored.depth_unit),
            depth_units_per_unit=DEPTH_STORAGE_SCALE[stored.depth_unit],
            depth_stride=stride,
            depth_encoding=stored.depth_storage.encoding,
            jpeg_quality=stored.jpeg_quality,
            mask_stride=stored.mask_stride,
            display_clouds=stored.display_clouds,
            unmatched_detection_id=UNMATCHED_DETECTION_ID,
            covariance_sigmas=COVARIANCE_SIGMAS,
            # Exact copies (None, int vs float) for replay; the fields below are for people.
            config_json=json.dumps(dict(config), sort_keys=True),
            sequence_json=json.dumps(sequence, sort_keys=True),
            camera_json=json.dumps(camera),
        ),
    )
    for name, values in (("config", config), ("sequence", sequence)):
        if _scalar_fields(values):  # AnyValues refuses an empty bundle
            rec.send_property(name, rr.AnyValues(**_scalar_fields(values)))
    if camera is not None:
        rec.send_property("camera", rr.AnyValues(**camera))
    rec.send_property(
        "versions",
        rr.AnyValues(
            grasp_viewer=_version("grasp-viewer"),
            rerun_sdk=rr.__version__,
            numpy=np.__version__,
            python=platform.python_version(),
        ),
    )
    if extra:
        log_property(rec, "run", extra)


def log_property(rec: rr.RecordingStream, name: str, values: Mapping[str, Any]) -> None:
    """A caller's property (e.g. "metrics" once the run is evaluated): its fields for people, and an
    exact JSON copy that Recording.logged_property(name) returns. values must be JSON-serialisable."""
    if name in RESERVED_PROPERTIES:
        raise ValueError(f"property name {name!r} is reserved by the recording layout")
    fields = _scalar_fields(values)
    rec.send_property(name, rr.AnyValues(**fields, json=json.dumps(dict(values), sort_keys=True)))


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def _scalar_fields(values: Mapping[str, Any]) -> dict[str, Any]:
    """The plain fields (str, number, bool) to show as AnyValues; None and nested values have no single
    Arrow type and live only in the JSON copy."""
    return {k: v for k, v in values.items() if isinstance(v, str | int | float | bool)}
