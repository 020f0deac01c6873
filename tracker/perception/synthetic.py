"""Synthetic perception: the providers that read a SyntheticSequence's renders instead of running models.

- detector: the scenario's noisy detections (jitter, occlusion misses, false positives, score model);
- depth: the exact metric depth map (unit "m", camera-frame z, NaN on the sky);
- segmenter: emulates a box-prompted SAM: the person whose full-extent GT box best overlaps the prompt
  (IoU), that person's visible pixels inside the prompt box; an empty mask when no box overlaps enough;
- embedder: a ReID stand-in. Each person has a base vector; two people's vectors have cosine 0.5 when
  dressed differently and 0.97 in the same clothes (the `dance` troupe, look-alike pairs). A crop's
  embedding mixes the base vectors of what it shows, by visible pixel counts (background down-weighted),
  plus per-crop noise, so an occluded person's crop looks partly like the person in front, as a real
  ReID model's would. Calibrated on OSNet x0.25 (shared data README): same person about 0.8 across
  frames, different people about 0.4;
- camera: the scenario's exact intrinsics.

All of them render through the sequence's per-frame cache, so one render serves every provider.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tracker.cues import iou2d
from tracker.depth_units import DepthUnit
from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.io.sequence import FrameContext
from tracker.io.synthetic.render import RenderedFrame
from tracker.io.synthetic.scene import FigureLook
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.masks import InstanceMask, box_pixel_bounds

EMBEDDING_BASE_STREAM = 4
EMBEDDING_NOISE_STREAM = 5


def _image_window(box: np.ndarray, image_shape: tuple[int, int]) -> tuple[slice, slice, int, int]:
    """Row and column slices of the in-image pixels whose centres fall inside a box, and its origin."""
    r0, r1, c0, c1 = box_pixel_bounds(box, image_shape)
    return slice(r0, r1), slice(c0, c1), r0, c0


class SyntheticProvider:
    """Binds a provider to its sequence and refuses frames of any other sequence."""

    role = "provider"

    def __init__(self, sequence: SyntheticSequence) -> None:
        self.sequence = sequence

    def _render(self, frame: FrameContext) -> RenderedFrame:
        self._check(frame)
        return self.sequence.frame(frame.index)

    def _check(self, frame: FrameContext) -> None:
        other = frame.sequence
        same = other is self.sequence or (
            isinstance(other, SyntheticSequence) and other.describe() == self.sequence.describe()
        )
        if not same:
            raise InputError(
                f"synthetic {self.role} works only on {self.sequence.source}; got a frame of {other.source}"
            )

    def describe(self) -> dict[str, Any]:
        return {"kind": f"synthetic-{self.role}", **self.sequence.describe(), **self._settings()}

    def _settings(self) -> dict[str, Any]:
        return {}


class SyntheticDetector(SyntheticProvider):
    role = "detector"
    cheap = False

    def check_sequence(self, info: SequenceInfo) -> None:
        """Boxes come from the sequence's own frames: nothing to check."""

    def detect(self, frame: FrameContext) -> np.ndarray:
        self._check(frame)  # detections need only the frame's ground truth, not a full render
        return self.sequence.detections(frame.index).copy()

    def _settings(self) -> dict[str, Any]:
        return {"noise": self.sequence.detection_noise.describe()}


class SyntheticDepth(SyntheticProvider):
    role = "depth"
    unit: DepthUnit = "m"
    uses_detections = False

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        return self._render(frame).depth.copy()

    def _settings(self) -> dict[str, Any]:
        return {"unit": self.unit, "exact": True}


class SyntheticSegmenter(SyntheticProvider):
    role = "segmenter"

    def __init__(self, sequence: SyntheticSequence, min_iou: float = 0.1) -> None:
        super().__init__(sequence)
        self.min_iou = min_iou

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        rendered = self._render(frame)
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        annotations = rendered.annotations
        iou = iou2d(boxes, annotations.boxes)
        masks = []
        for k, box in enumerate(boxes):
            best = int(np.argmax(iou[k])) if iou.shape[1] else -1
            if best < 0 or iou[k, best] < self.min_iou:
                masks.append(InstanceMask.empty())
                continue
            rows, cols, r0, c0 = _image_window(box, rendered.instance_ids.shape)
            crop = InstanceMask.from_full(rendered.instance_ids[rows, cols] == annotations.ids[best])
            masks.append(InstanceMask(crop.x0 + c0, crop.y0 + r0, crop.bitmap) if crop.area else crop)
        return masks

    def _settings(self) -> dict[str, Any]:
        return {"selection": "max_gt_box_iou", "min_iou": self.min_iou}


def _outfit(look: FigureLook) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """What a ReID model mostly sees of a person: the clothes."""
    return (look.shirt_rgb, look.trousers_rgb, look.stripe_cycles)


class SyntheticEmbedder(SyntheticProvider):
    role = "embedder"

    def __init__(
        self,
        sequence: SyntheticSequence,
        dimension: int = 128,
        noise: float = 0.5,
        background_weight: float = 0.25,
        identity_similarity: float = 0.5,
        same_outfit_similarity: float = 0.97,
    ) -> None:
        """identity_similarity: cosine between the base vectors of two people dressed differently;
        same_outfit_similarity: between two people in the same clothes (shirt, trousers, stripes)."""
        super().__init__(sequence)
        self.dimension = dimension
        self.noise = noise
        self.background_weight = background_weight
        self.identity_similarity = identity_similarity
        self.same_outfit_similarity = same_outfit_similarity
        self._bases = self._base_vectors()

    def _base_vectors(self) -> np.ndarray:
        """(max id + 1, D) unit vectors: row 0 the background, row i person i.

        A person's vector mixes a direction common to everyone, one per outfit and one of their own, in
        proportions that give the two cosines above: ReID sees clothes first.
        """
        walkers = self.sequence.scene.walkers
        outfits = sorted({_outfit(w.look) for w in walkers})
        max_id = max((w.person_id for w in walkers), default=0)
        rng = np.random.default_rng([self.sequence.seed, EMBEDDING_BASE_STREAM])
        vectors = rng.standard_normal((2 + len(outfits) + max_id, self.dimension))
        vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
        common, background = vectors[0], vectors[1]
        outfit_vectors, own = vectors[2 : 2 + len(outfits)], vectors[2 + len(outfits) :]
        s, o = self.identity_similarity, self.same_outfit_similarity
        bases = np.zeros((max_id + 1, self.dimension))
        bases[0] = background
        for walker in walkers:
            outfit = outfit_vectors[outfits.index(_outfit(walker.look))]
            dressed = (
                math.sqrt((o - s) / (1.0 - s)) * outfit
                + math.sqrt((1.0 - o) / (1.0 - s)) * own[walker.person_id - 1]
            )
            vector = math.sqrt(s) * common + math.sqrt(1.0 - s) * dressed
            bases[walker.person_id] = vector / np.linalg.norm(vector)
        return bases

    def embed(self, frame: FrameContext, boxes: np.ndarray) -> np.ndarray:
        rendered = self._render(frame)
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        bases = self._bases
        out = np.empty((boxes.shape[0], self.dimension))
        for k, box in enumerate(boxes):
            rows, cols, _, _ = _image_window(box, rendered.instance_ids.shape)
            counts = np.bincount(rendered.instance_ids[rows, cols].ravel(), minlength=bases.shape[0]).astype(
                np.float64
            )
            if not counts.any():
                counts[0] = 1.0  # a box off the image shows nothing but "background"
            counts[0] *= self.background_weight
            mix = (counts / counts.sum()) @ bases
            mix /= max(np.linalg.norm(mix), 1e-12)
            # Noise is seeded by the frame and the box itself, so a crop's embedding is the same whatever
            # other boxes are asked for alongside it.
            quantised = [round(v * 100.0) & 0xFFFFFFFF for v in box.tolist()]
            rng = np.random.default_rng([self.sequence.seed, EMBEDDING_NOISE_STREAM, frame.index, *quantised])
            noisy = mix + rng.standard_normal(self.dimension) * (self.noise / math.sqrt(self.dimension))
            out[k] = noisy / np.linalg.norm(noisy)
        return out.astype(np.float32)

    def _settings(self) -> dict[str, Any]:
        return {
            "dimension": self.dimension,
            "noise": self.noise,
            "background_weight": self.background_weight,
            "identity_similarity": self.identity_similarity,
            "same_outfit_similarity": self.same_outfit_similarity,
        }


class SyntheticCamera(SyntheticProvider):
    role = "camera"

    def camera(self, info: SequenceInfo) -> Camera:
        rig = self.sequence.scene.rig
        if (info.width, info.height) != (rig.width, rig.height):
            raise InputError(
                f"synthetic camera is {rig.width}x{rig.height}; the sequence {info.name} is "
                f"{info.width}x{info.height}"
            )
        return rig.camera

    def _settings(self) -> dict[str, Any]:
        camera = self.sequence.camera
        return {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy}


@dataclass(frozen=True)
class SyntheticPerception:
    """All five synthetic providers of one sequence."""

    detector: SyntheticDetector
    depth: SyntheticDepth
    segmenter: SyntheticSegmenter
    embedder: SyntheticEmbedder
    camera: SyntheticCamera

    @classmethod
    def for_sequence(cls, sequence: SyntheticSequence) -> SyntheticPerception:
        return cls(
            detector=SyntheticDetector(sequence),
            depth=SyntheticDepth(sequence),
            segmenter=SyntheticSegmenter(sequence),
            embedder=SyntheticEmbedder(sequence),
            camera=SyntheticCamera(sequence),
        )
