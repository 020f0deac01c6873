"""Perception: the chosen providers, run frame by frame over a sequence through the cache.

Per frame it yields a PerceivedFrame (detections, depth, masks for the detections, embeddings, camera)
that turns into the tracker's FrameInputs; the box-prompted segmenter stays bound to the frame so the
tracker can prompt it with its predicted boxes. Everything a provider returns is checked here, so a
broken map or model says which frame it broke on; a detector with a `check_sequence(info)` method (a
detections file) checks the whole sequence before the first frame.

A sequence with image_fingerprints() (MotSequence) has them compared with the cache's: the frames whose
images changed are recomputed, with one InputWarning naming them and the components recomputed.

Such a sequence of image files is also perceived ahead: while the tracker works on frame t (and has
its box prompts segmented on the worker pool), background threads read frames t + 1 and t + 2 (AHEAD_FRAMES)
and compute their detections, depth, masks and embeddings, so the cores stay busy between the per-box
batches. Each frame's perception depends on that frame alone, so the frames are those of a run without
it, in the same order; an error surfaces when its frame is reached. A video is perceived ahead too (its
reader decodes under a lock, in order); a synthetic sequence is perceived in line (its renderer keeps
state that one thread at a time may use).
"""

from __future__ import annotations

import functools
import threading
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tracker.depth_units import DepthUnit
from tracker.errors import InputError, InputWarning
from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.io.box_limits import image_limit, outside_image
from tracker.io.sequence import FrameContext, Sequence
from tracker.masks import InstanceMask
from tracker.perception.base import CameraSource, DepthEstimator, Detector, Embedder, Segmenter
from tracker.perception.cache import ComponentCache, PerceptionCache, settings_key
from tracker.perception.workers import worker_count

AHEAD_FRAMES = 2
"""Frames perceived ahead at once (fewer with fewer workers). With one, the pool idled whenever the tracker
waited for the next frame and that frame was down to its last box or its own serial work (reading the
image, cropping): TUD-Stadtmitte with GrabCut and OSNet on 2 cores kept 1.81 of them busy; with two,
whose boxes share the pool, 1.98. Not more: each frame's per-frame models (YOLOX, depth) already spread
one call over every core, and frames side by side would multiply their threads."""


@dataclass
class ComponentStats:
    computed: int = 0
    cached: int = 0
    seconds: float = 0.0
    """Seconds computing (the provider's own time)."""
    read_seconds: float = 0.0
    """Seconds reading from (and writing to) the cache."""


def sequence_identity(sequence: Sequence) -> dict[str, Any]:
    """What makes a sequence the same sequence for caching: source, name, size, length, and what its
    describe() adds or replaces (a scenario's seed, a folder's resolved path)."""
    info = sequence.info
    identity: dict[str, Any] = {
        "name": info.name,
        "source": sequence.source,
        "length": info.length,
        "width": info.width,
        "height": info.height,
    }
    identity.update(sequence.describe())
    return identity


def prompt_boxes(boxes: np.ndarray) -> np.ndarray:
    """Prompt boxes rounded to whole pixels (at least one pixel wide and high), as int32 (K, 4).

    Rounding before segmenting makes an answer a function of the rounded box alone, so a cached answer
    is exactly what segmenting again would give: runs are the same with or without the cache.
    """
    rounded = np.rint(np.asarray(boxes, dtype=np.float64)[:, :4]).astype(np.int32).reshape(-1, 4)
    rounded[:, 2] = np.maximum(rounded[:, 2], rounded[:, 0] + 1)
    rounded[:, 3] = np.maximum(rounded[:, 3], rounded[:, 1] + 1)
    return rounded


@dataclass
class PromptAnswers:
    """The segmenter answering the tracker's box prompts on one frame, through the prompt cache."""

    segmenter: Segmenter
    context: FrameContext
    cache: ComponentCache | None
    stats: ComponentStats

    def __call__(self, boxes: np.ndarray) -> list[InstanceMask]:
        prompts = prompt_boxes(boxes)
        index = self.context.index
        known_boxes, known_masks = (self.cache.peek(index) if self.cache is not None else None) or (
            np.empty((0, 4), np.int32),
            [],
        )
        answers = {tuple(b): m for b, m in zip(known_boxes.tolist(), known_masks, strict=True)}
        missing = [i for i, b in enumerate(prompts.tolist()) if tuple(b) not in answers]
        if missing:
            started = time.perf_counter()
            fresh = self.segmenter.segment(self.context, prompts[missing].astype(np.float64))
            self.stats.seconds += time.perf_counter() - started
            self.stats.computed += len(missing)
            for i, mask in zip(missing, fresh, strict=True):
                answers[tuple(prompts[i].tolist())] = mask
            if self.cache is not None:
                keys = list(answers)
                self.cache.put(index, (np.array(keys, np.int32).reshape(-1, 4), [answers[k] for k in keys]))
        self.stats.cached += len(prompts) - len(missing)
        return [answers[tuple(b)] for b in prompts.tolist()]


@dataclass
class PerceivedFrame:
    context: FrameContext
    detections: np.ndarray
    depth: np.ndarray | None
    depth_unit: DepthUnit
    masks: list[InstanceMask] | None
    embeddings: np.ndarray | None
    camera: Camera | None
    prompts: PromptAnswers | None = field(default=None, repr=False)
    """Answers the tracker's box prompts on this frame (None without a segmenter)."""

    @property
    def index(self) -> int:
        return self.context.index

    def inputs(self) -> FrameInputs:
        """The tracker's inputs; the segmenter answers prompts on this frame's image."""
        segment = self.prompts
        try:
            return FrameInputs(
                self.detections,
                self.depth,
                self.depth_unit,
                self.masks,
                self.embeddings,
                self.camera,
                segment,
                self.context.image_shape,
            )
        except ValueError as error:
            raise InputError(f"{self.context.sequence.source}: frame {self.index}: {error}") from None


class Perception:
    """Detector (required) plus optional depth, segmenter, embedder and camera source, with a cache."""

    def __init__(
        self,
        detector: Detector,
        depth: DepthEstimator | None = None,
        segmenter: Segmenter | None = None,
        embedder: Embedder | None = None,
        camera: CameraSource | None = None,
        cache: PerceptionCache | None = None,
    ) -> None:
        self.detector = detector
        self.depth = depth
        self.segmenter = segmenter
        self.embedder = embedder
        self.camera_source = camera
        self.cache = cache
        self.stats: dict[str, ComponentStats] = {}
        self._stats_lock = threading.Lock()

    def seconds(self) -> dict[str, tuple[float, float]]:
        """(computing, reading the cache) seconds per component since the frames began."""
        return {name: (stats.seconds, stats.read_seconds) for name, stats in self.stats.items()}

    def describe(self) -> dict[str, Any]:
        """Every provider's settings, as recorded in a run's config."""
        return {
            "detector": self.detector.describe(),
            "depth": None if self.depth is None else self.depth.describe(),
            "masks": None if self.segmenter is None else self.segmenter.describe(),
            "reid": None if self.embedder is None else self.embedder.describe(),
            "camera": None if self.camera_source is None else self.camera_source.describe(),
        }

    def camera_for(self, sequence: Sequence) -> Camera | None:
        if self.camera_source is not None:
            return self.camera_source.camera(sequence.info)
        return sequence.camera

    def frames(
        self, sequence: Sequence, first: int = 1, last: int | None = None, ahead: bool | None = None
    ) -> Iterator[PerceivedFrame]:
        """Frames first..last (default: the whole sequence) in order, perceived or read from the cache;
        perceived ahead when `ahead` (default: for a sequence of image files, see the module)."""
        last = sequence.info.length if last is None else last
        self.detector.check_sequence(sequence.info)
        camera = self.camera_for(sequence)
        caches = self._open_caches(sequence)

        def perceive(index: int) -> PerceivedFrame:
            return self._perceive(FrameContext(sequence, index), camera, caches, last)

        if ahead is None:
            # Frames read from files may be read from several threads at once (a video under its lock).
            ahead = sequence.image_fingerprints() is not None
        frames_ahead = min(AHEAD_FRAMES, worker_count()) if ahead else 0
        background = ThreadPoolExecutor(frames_ahead, "perception-ahead") if frames_ahead else None
        pending: dict[int, Future[PerceivedFrame]] = {}
        try:
            for index in range(first, last + 1):
                if background is None:
                    yield perceive(index)
                    continue
                # This frame (submitted already, except the first) and the next frames_ahead: while the
                # tracker holds this one, that many are perceived.
                for later in range(index, min(index + frames_ahead, last) + 1):
                    if later not in pending:
                        pending[later] = background.submit(perceive, later)
                yield pending.pop(index).result()
        finally:
            if background is not None:
                # Frames being perceived finish (their results are kept); those not started are dropped.
                background.shutdown(wait=True, cancel_futures=True)
            # Also when the consumer stops early (Ctrl-C): what was computed stays computed.
            for cache in caches.values():
                if cache is not None:
                    cache.flush()

    # --- internals ----------------------------------------------------------------------------------
    def _open_caches(self, sequence: Sequence) -> dict[str, ComponentCache | None]:
        caches: dict[str, ComponentCache | None] = dict.fromkeys(
            ("detections", "depth", "masks", "embeddings", "prompts")
        )
        # "prompts": the segmenter answering the tracker's own box prompts (predicted or last boxes).
        self.stats = {name: ComponentStats() for name in caches}
        if self.cache is None:
            return caches
        identity = sequence_identity(sequence)
        component = functools.partial(
            self.cache.component, identity, fingerprints=sequence.image_fingerprints()
        )
        detector_description = {"detector": self.detector.describe()}
        detector_key = settings_key(detector_description)
        if not self.detector.cheap:
            caches["detections"] = component("detections", detector_description)
        # Depth priors read the boxes, so depth depends on the detector; image models do not.
        if self.depth is not None:
            depth_description = {"depth": self.depth.describe()}
            if self.depth.uses_detections:
                depth_description["detections"] = detector_key
            caches["depth"] = component("depth", depth_description)
        if self.segmenter is not None:
            caches["masks"] = component(
                "masks", {"masks": self.segmenter.describe(), "detections": detector_key}
            )
            caches["prompts"] = component("prompts", {"masks": self.segmenter.describe()})
        if self.embedder is not None:
            caches["embeddings"] = component(
                "embeddings", {"reid": self.embedder.describe(), "detections": detector_key}
            )
        _warn_changed_images(sequence, caches)
        return caches

    def _cached(
        self, name: str, caches: dict[str, ComponentCache | None], frame: int, last: int, compute: Any
    ) -> Any:
        """The component's value on `frame`, computed or from its cache, its seconds counted. Frames are
        perceived side by side, so each call times itself and adds to the stats under the lock."""
        cache = caches[name]
        computing: list[float] = []

        def timed() -> Any:
            started = time.perf_counter()
            value = compute()
            computing.append(time.perf_counter() - started)
            return value

        started = time.perf_counter()
        value = timed() if cache is None else cache.get(frame, timed, last)
        elapsed = time.perf_counter() - started
        with self._stats_lock:
            stats = self.stats[name]
            if computing:
                stats.computed += 1
                stats.seconds += computing[0]
            else:
                stats.cached += 1
            if cache is not None:
                stats.read_seconds += elapsed - sum(computing)
        return value

    def _perceive(
        self,
        context: FrameContext,
        camera: Camera | None,
        caches: dict[str, ComponentCache | None],
        last: int,
    ) -> PerceivedFrame:
        where = f"{context.sequence.source}: frame {context.index}"
        height, width = context.image_shape
        detections = self._cached(
            "detections",
            caches,
            context.index,
            last,
            lambda: _checked_detections(self.detector.detect(context), where, width, height),
        )
        depth = None
        unit: DepthUnit = "m"
        # The providers are bound to locals: a closure sees them as narrowed from None.
        if (estimator := self.depth) is not None:
            unit = estimator.unit
            # As float32, the tracker's dtype and the cache's: a map is the same with or without the cache.
            depth = self._cached(
                "depth",
                caches,
                context.index,
                last,
                lambda: np.asarray(estimator.estimate(context, detections), dtype=np.float32),
            )
            if depth.shape != (height, width):
                raise InputError(
                    f"{where}: depth map is {depth.shape[1]}x{depth.shape[0]}, image is {width}x{height}"
                )
        masks = None
        if (segmenter := self.segmenter) is not None:
            masks = self._cached(
                "masks",
                caches,
                context.index,
                last,
                lambda: list(segmenter.segment(context, detections[:, :4])),
            )
            if len(masks) != detections.shape[0]:
                raise InputError(f"{where}: {len(masks)} masks for {detections.shape[0]} detections")
        embeddings = None
        if (embedder := self.embedder) is not None:
            embeddings = self._cached(
                "embeddings",
                caches,
                context.index,
                last,
                lambda: np.asarray(embedder.embed(context, detections[:, :4]), dtype=np.float32),
            )
            if embeddings.shape[0] != detections.shape[0]:
                raise InputError(
                    f"{where}: {embeddings.shape[0]} embeddings for {detections.shape[0]} detections"
                )
        prompts = None
        if self.segmenter is not None:
            prompts = PromptAnswers(self.segmenter, context, caches["prompts"], self.stats["prompts"])
        return PerceivedFrame(context, detections, depth, unit, masks, embeddings, camera, prompts)


def _warn_changed_images(sequence: Sequence, caches: dict[str, ComponentCache | None]) -> None:
    """One line naming the frames whose images changed since they were cached and what is recomputed."""
    changed = {name: c.changed_frames for name, c in caches.items() if c is not None and c.changed_frames}
    if not changed:
        return
    frames = sorted({f for listed in changed.values() for f in listed})
    shown = ", ".join(map(str, frames[:5])) + (f" and {len(frames) - 5} more" if len(frames) > 5 else "")
    warnings.warn(
        f"{sequence.source}: images changed since they were cached (frames {shown}); recomputing "
        f"{', '.join(changed)} for them",
        InputWarning,
        stacklevel=3,
    )


def _checked_detections(detections: np.ndarray, where: str, width: int, height: int) -> np.ndarray:
    dets = np.asarray(detections, dtype=np.float64)
    if dets.size == 0:
        return np.empty((0, 5))
    if dets.ndim != 2 or dets.shape[1] != 5:
        raise InputError(f"{where}: detector returned shape {dets.shape}, expected (N, 5)")
    if not np.isfinite(dets).all():
        raise InputError(f"{where}: detector returned NaN or infinite values")
    outside = np.flatnonzero(outside_image(dets[:, :4], width, height))
    if outside.size:
        x1, y1, x2, y2 = dets[outside[0], :4].tolist()
        raise InputError(
            f"{where}: detector returned the box ({x1:g}, {y1:g}, {x2:g}, {y2:g}), which cannot be real: "
            f"{image_limit(width, height)}"
        )
    return dets
