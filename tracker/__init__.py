"""GRASPTrack as a library: depth-aware tracking-by-detection on an OC-SORT base (no Rerun, no CLI).

The public names, importable from `tracker` itself:

    from tracker import GraspTracker, FrameInputs, preset

    tracker = GraspTracker(preset("grasptrack"))
    result = tracker.update(FrameInputs(detections, depth, "relative255", masks=masks, camera=camera))

Each name lives in the module that owns its idea (`tracker.grasptrack`, `tracker.config`, ...); this
package loads that module on first use, so `import tracker.io.mot` does not import the tracker, scipy
and lap with it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tracker.cloud_stats import CloudStats
    from tracker.config import GRASPTRACK, OCSORT, TrackerConfig, preset
    from tracker.depth_units import DEFAULT_VOXEL_SIZE, DepthUnit
    from tracker.errors import InputError, InputWarning
    from tracker.frame import FrameInputs, FrameResult
    from tracker.grasptrack import GraspTracker
    from tracker.io.mot import SequenceInfo
    from tracker.io.mot_sequence import MotSequence, open_split
    from tracker.io.sequence import FrameContext, Sequence
    from tracker.masks import InstanceMask
    from tracker.metrics import SequenceMetrics, evaluate_layout, evaluation_layout
    from tracker.trace import FrameTrace, StageTrace, TrackEvent, TrackTrace
    from tracker.voxels import voxel_iou_matrix

_HOMES = {
    "tracker.cloud_stats": ("CloudStats",),
    "tracker.config": ("GRASPTRACK", "OCSORT", "TrackerConfig", "preset"),
    "tracker.depth_units": ("DEFAULT_VOXEL_SIZE", "DepthUnit"),
    "tracker.errors": ("InputError", "InputWarning"),
    "tracker.frame": ("FrameInputs", "FrameResult"),
    "tracker.grasptrack": ("GraspTracker",),
    "tracker.io.mot_sequence": ("MotSequence", "open_split"),
    "tracker.io.mot": ("SequenceInfo",),
    "tracker.io.sequence": ("FrameContext", "Sequence"),
    "tracker.masks": ("InstanceMask",),
    "tracker.metrics": ("SequenceMetrics", "evaluate_layout", "evaluation_layout"),
    "tracker.trace": ("FrameTrace", "StageTrace", "TrackEvent", "TrackTrace"),
    "tracker.voxels": ("voxel_iou_matrix",),
}
_MODULE_OF = {name: module for module, names in _HOMES.items() for name in names}

# Written out (not derived from _HOMES) so that tools reading the file see the public names.
__all__ = [
    "DEFAULT_VOXEL_SIZE",
    "GRASPTRACK",
    "OCSORT",
    "CloudStats",
    "DepthUnit",
    "FrameContext",
    "FrameInputs",
    "FrameResult",
    "FrameTrace",
    "GraspTracker",
    "InputError",
    "InputWarning",
    "InstanceMask",
    "MotSequence",
    "Sequence",
    "SequenceInfo",
    "SequenceMetrics",
    "StageTrace",
    "TrackEvent",
    "TrackTrace",
    "TrackerConfig",
    "evaluate_layout",
    "evaluation_layout",
    "open_split",
    "preset",
    "voxel_iou_matrix",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'tracker' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
