"""SyntheticSequence: a named scenario as a Sequence, rendered lazily frame by frame.

A frame is rendered once and kept in a small LRU cache, so the image, the depth map and the instance
ids that the synthetic providers read come from one render. Ground truth and detections of all frames
need only visibility, so they come from geometry-only renders (no shading) and are kept for good; with
a perception cache (keep_annotations_in) they are also kept on disk, because a run on cached perception
would otherwise spend most of its time rendering its ground truth again (`crowd`: 8 s of 15).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import GroundTruth, SequenceInfo
from tracker.io.synthetic.detections import DetectionNoise, synthetic_detections
from tracker.io.synthetic.render import FrameAnnotations, RenderedFrame, Renderer
from tracker.io.synthetic.scenarios import SCENARIOS, ScenarioSpec

DEFAULT_SCENARIO = "demo"
MODEL_VERSION = 1
"""Version of the rendering and noise models; bump it when they change outputs for an unchanged scene."""


class AnnotationStore(Protocol):
    """Where a sequence keeps its frames' annotations between runs: what it asks of a perception cache's
    component (tracker.perception.cache.ComponentCache), named here so that io does not import perception."""

    def get(self, frame: int, compute: Callable[[], Any], last_frame: int) -> Any:
        """The stored value of `frame`, or `compute()`'s, stored (last_frame: the sequence's last frame)."""
        ...


class SyntheticSequence:
    """A synthetic scenario presenting the Sequence protocol (frames 1..length)."""

    def __init__(
        self,
        spec: ScenarioSpec,
        seed: int = 0,
        frames: int | None = None,
        detection_noise: DetectionNoise | None = None,
        cache_frames: int = 8,
    ) -> None:
        if frames is not None and frames < 1:
            raise InputError(f"scenario:{spec.name}: --frames must be at least 1, got {frames}")
        self.spec = spec
        self.seed = seed
        self.scene = spec.scene(frames)
        self.detection_noise = detection_noise or DetectionNoise()
        rig = self.scene.rig
        self.info = SequenceInfo(
            name=spec.name,
            length=self.scene.length,
            width=rig.width,
            height=rig.height,
            frame_rate=self.scene.frame_rate,
        )
        self.source = f"scenario:{spec.name}"
        self._renderer = Renderer(self.scene, seed)
        self._cache_frames = cache_frames
        self._frames: OrderedDict[int, RenderedFrame] = OrderedDict()
        self._annotations: dict[int, FrameAnnotations] = {}
        self._annotation_cache: AnnotationStore | None = None
        self._detections: dict[int, np.ndarray] = {}

    def describe(self) -> dict[str, Any]:
        """What determines every output of this sequence (perception caches key on it)."""
        return {
            "scenario": self.spec.name,
            "seed": self.seed,
            "frames": self.info.length,
            "scene": self.scene.fingerprint(),
            "model_version": MODEL_VERSION,
        }

    def image_fingerprints(self) -> None:
        """Rendered, not read from files: describe() identifies the content."""
        return None

    def _check(self, frame: int) -> int:
        if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
            raise InputError(f"{self.source}: frame {frame!r} is not an integer")
        if not 1 <= frame <= self.info.length:
            raise InputError(f"{self.source}: frame {frame} is out of range 1..{self.info.length}")
        return int(frame)

    def frame(self, frame: int) -> RenderedFrame:
        """The full render of a frame (image, depth, instance ids, annotations), cached."""
        frame = self._check(frame)
        cached = self._frames.get(frame)
        if cached is not None:
            self._frames.move_to_end(frame)
            return cached
        rendered = self._renderer.render(frame)
        self._frames[frame] = rendered
        self._annotations[frame] = rendered.annotations
        while len(self._frames) > self._cache_frames:
            self._frames.popitem(last=False)
        return rendered

    def keep_annotations_in(self, cache: AnnotationStore) -> None:
        """Read each frame's annotations from `cache` (an "annotations" component of this sequence's
        identity), rendering and adding only the frames it lacks."""
        self._annotation_cache = cache

    def annotations(self, frame: int) -> FrameAnnotations:
        """GT ids, full-extent boxes and visibility of a frame (a geometry-only render when not cached)."""
        frame = self._check(frame)
        if frame not in self._annotations:
            cache = self._annotation_cache
            if cache is None:
                self._annotations[frame] = self._renderer.render(frame, shade=False).annotations
            else:
                rows = cache.get(
                    frame,
                    lambda: self._renderer.render(frame, shade=False).annotations.as_rows(),
                    self.info.length,
                )
                self._annotations[frame] = FrameAnnotations.from_rows(rows)
        return self._annotations[frame]

    def detections(self, frame: int) -> np.ndarray:
        """(N, 5) noisy detections x1, y1, x2, y2, score of a frame."""
        frame = self._check(frame)
        if frame not in self._detections:
            self._detections[frame] = synthetic_detections(
                self.annotations(frame), self.scene.rig, self.detection_noise, self.seed, frame
            )
        return self._detections[frame]

    # --- the Sequence protocol ----------------------------------------------------------------------
    def image(self, frame: int) -> np.ndarray:
        image = self.frame(frame).image
        assert image is not None  # full renders always shade
        return image

    def depth(self, frame: int) -> np.ndarray:
        """(H, W) float32 exact metric depth (camera-frame z), NaN where no surface is hit."""
        return self.frame(frame).depth

    @property
    def ground_truth(self) -> GroundTruth:
        """MOT17-style ground truth of all frames: full-extent boxes, consider flag 1, class 1, visibility."""
        per_frame = [self.annotations(f) for f in range(1, self.info.length + 1)]
        counts = [a.ids.size for a in per_frame]
        boxes = np.concatenate([a.boxes for a in per_frame]).reshape(-1, 4)
        total = int(sum(counts))
        return GroundTruth(
            frames=np.repeat(np.arange(1, self.info.length + 1, dtype=np.int64), counts),
            ids=np.concatenate([a.ids for a in per_frame]).astype(np.int64),
            boxes=np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1),
            consider=np.ones(total),
            classes=np.ones(total),
            visibility=np.concatenate([a.visibility for a in per_frame]).astype(np.float64),
            source=Path(self.source) / "gt",
        )

    @property
    def public_detections_file(self) -> None:
        """None: a scenario's noisy detections come from its provider (an exported folder has them in
        det/det.txt)."""
        return None

    @property
    def camera(self) -> Camera:
        return self.scene.rig.camera


def load_scenario(
    name: str = DEFAULT_SCENARIO,
    seed: int = 0,
    frames: int | None = None,
    detection_noise: DetectionNoise | None = None,
    size: tuple[int, int] | None = None,
) -> SyntheticSequence:
    """The named scenario as a sequence, at its own image size or at `size` (width, height: the same view,
    ScenarioSpec.at_size); an unknown name or another aspect ratio raises InputError."""
    spec = SCENARIOS.get(name)
    if spec is None:
        raise InputError(f"unknown scenario {name!r}; known scenarios: {', '.join(SCENARIOS)}")
    if size is not None:
        try:
            spec = spec.at_size(*size)
        except ValueError as error:
            raise InputError(f"--size {size[0]}x{size[1]}: {error}") from None
    return SyntheticSequence(spec, seed=seed, frames=frames, detection_noise=detection_noise)
