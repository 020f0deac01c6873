"""The provider interfaces. Each provider says what it is (`describe`) so that caches and recordings
know exactly which settings produced a result; two providers with equal descriptions must give equal
outputs on the same frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tracker.depth_units import DepthUnit
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask


@runtime_checkable
class Provider(Protocol):
    def describe(self) -> dict[str, Any]:
        """JSON-serialisable settings that determine the output: kind, model file and its hash, thresholds."""
        ...


@runtime_checkable
class Detector(Provider, Protocol):
    cheap: bool
    """Reading the detections again is faster than reading a cache of them (a detections file): the
    perception cache then keeps none."""

    def detect(self, frame: FrameContext) -> np.ndarray:
        """(N, 5) float64 x1, y1, x2, y2, score of the people in the frame."""
        ...

    def check_sequence(self, info: SequenceInfo) -> None:
        """Before the first frame: InputError when its boxes cannot belong to this sequence (a file's
        boxes far outside the image); detectors that look at the frames accept every sequence."""
        ...


@runtime_checkable
class DepthEstimator(Provider, Protocol):
    unit: DepthUnit
    """Unit of the maps it returns; larger values are always farther."""
    uses_detections: bool
    """The map is built from the frame's detections (a prior painted into the boxes), so a cached map
    holds only for the detector that gave them: the cache key then includes the detector's."""

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        """(H, W) float32 depth at the image size; invalid pixels are NaN. `detections` (N, 5) is there
        for priors built from boxes; image models ignore it."""
        ...


@runtime_checkable
class Segmenter(Provider, Protocol):
    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        """One instance mask per x1, y1, x2, y2 box prompt (K, 4), in the same order."""
        ...


@runtime_checkable
class Embedder(Provider, Protocol):
    def embed(self, frame: FrameContext, boxes: np.ndarray) -> np.ndarray:
        """(K, D) float32 L2-normalised appearance embeddings of the box crops."""
        ...


@runtime_checkable
class CameraSource(Provider, Protocol):
    def camera(self, info: SequenceInfo) -> Camera:
        """Intrinsics for a sequence of this size."""
        ...


@dataclass(frozen=True)
class ModelStatus:
    """What `grasp-viewer models` prints for one model adapter."""

    adapter: str
    """The flag value that selects it, e.g. `--depth depth-anything`."""
    model: str
    """Model name / variant (e.g. "Depth-Anything-V2-Small-hf")."""
    searched: tuple[str, ...]
    """Where it looks for weights, in order."""
    found: str | None
    """The weights it would load now, or None."""
    fetch_command: str
    """What a user with internet runs to get the weights."""
