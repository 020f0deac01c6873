"""A synthetic traced run for the recording tests and benchmark: people-like ellipses over a depth map.

Walkers move at constant speed at their own depth; the depth map is a ground plane plus the walkers
(z-buffered, so nearer walkers hide farther ones), the masks are the visible pixels, the image is a
gradient with texture and noise. One walker crosses another in front of it, one dips below the high
score threshold (the BYTE stage), one leaves the image (lost, then death). Positions are fractions of
the image size, so the same scene renders at any resolution. The tracker runs with trace=True.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker.config import GRASPTRACK, TrackerConfig
from tracker.frame import BoxSegmenter, FrameInputs, FrameResult
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.io.mot import SequenceInfo
from tracker.masks import InstanceMask

SCENE_CONFIG = GRASPTRACK.replace(max_age=8)
"""The paper preset with a short max_age, so a walker that leaves dies within a short test sequence."""


@dataclass(frozen=True)
class Walker:
    """An upright ellipse: centre and radii as fractions of width/height, speed in fractions per frame."""

    cx: float
    cy: float
    rx: float
    ry: float
    depth_m: float
    vx: float
    vy: float = 0.0
    depth_rate_m: float = 0.0
    low_score_frames: tuple[int, int] = (0, 0)
    """Frames [start, stop) where the detector is unsure (score 0.45: the BYTE stage only)."""


def default_walkers(count: int) -> list[Walker]:
    """`count` walkers: 0 crosses in front of 1, 2 has low-score frames, 3 walks out of the image."""
    scripted = [
        Walker(0.15, 0.55, 0.05, 0.22, 4.0, 0.012),
        Walker(0.65, 0.55, 0.05, 0.22, 9.0, -0.008),
        Walker(0.45, 0.70, 0.04, 0.15, 6.5, 0.0, 0.0, 0.02, (12, 16)),
        Walker(0.85, 0.45, 0.04, 0.16, 11.0, 0.03),
    ]
    rng = np.random.default_rng(7)
    extra = [
        Walker(
            float(rng.uniform(0.1, 0.9)),
            float(rng.uniform(0.4, 0.7)),
            float(rng.uniform(0.025, 0.045)),
            float(rng.uniform(0.1, 0.2)),
            float(rng.uniform(3.0, 14.0)),
            float(rng.uniform(-0.004, 0.004)),
        )
        for _ in range(max(0, count - len(scripted)))
    ]
    return (scripted + extra)[:count]


@dataclass
class TracedFrame:
    index: int
    """1-based frame number, as in MOT sequences."""
    inputs: FrameInputs
    image: np.ndarray
    """(H, W, 3) uint8 RGB."""
    result: FrameResult


@dataclass
class TracedRun:
    sequence: SequenceInfo
    camera: Camera
    config: TrackerConfig
    frames: list[TracedFrame]


def render(
    walkers: list[Walker], frame: int, width: int, height: int, rng: np.random.Generator, depth_noise_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Image, depth (float32 m), owner map (walker index per pixel, -1 ground) and amodal boxes."""
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float32)
    # Ground plane: far at the top of the image, near at the bottom.
    depth = (25.0 - 22.0 * rows / height).astype(np.float32)
    owner = np.full((height, width), -1, np.int32)
    boxes = []
    for index, walker in enumerate(walkers):
        cx = (walker.cx + walker.vx * frame) * width
        cy = (walker.cy + walker.vy * frame) * height
        rx, ry = walker.rx * width, walker.ry * height
        z = walker.depth_m + walker.depth_rate_m * frame
        inside = ((cols + 0.5 - cx) / rx) ** 2 + ((rows + 0.5 - cy) / ry) ** 2 < 1.0
        surface = (z + 0.3 * ((cols + 0.5 - cx) / rx) ** 2).astype(np.float32)
        nearer = inside & (surface < depth)
        depth[nearer] = surface[nearer]
        owner[nearer] = index
        boxes.append([cx - rx, cy - ry, cx + rx, cy + ry])
    if depth_noise_m > 0:
        depth += rng.normal(0.0, depth_noise_m, depth.shape).astype(np.float32)
    base = np.stack([255 * cols / width, 255 * rows / height, 96 + 64 * np.sin(cols / 17.0)], axis=-1)
    palette = np.array([[220, 60, 60], [60, 200, 80], [60, 90, 220], [230, 200, 40]], np.float32)
    shade = palette[np.maximum(owner, 0) % len(palette)] * (0.8 + 0.2 * np.sin(rows / 5.0))[..., None]
    image = np.where((owner >= 0)[..., None], shade, base) + rng.normal(0.0, 6.0, (height, width, 3))
    return np.clip(image, 0, 255).astype(np.uint8), depth, owner, np.array(boxes).reshape(-1, 4)


def prompt_segmenter(owner: np.ndarray) -> BoxSegmenter:
    """A box-prompted segmenter that answers with the visible pixels of the walker filling most of the box.

    (A box mask would include the ground behind the walker, whose far depth ruins the track's cloud.)
    """
    shape = (int(owner.shape[0]), int(owner.shape[1]))

    def segment(boxes: np.ndarray) -> list[InstanceMask]:
        masks = []
        for box in boxes:
            inside = InstanceMask.from_box(box, shape).to_full(shape)
            counts = np.bincount(owner[inside] + 1, minlength=2)
            best = int(np.argmax(counts[1:])) if counts[1:].any() else -1
            masks.append(InstanceMask.from_full(inside & (owner == best)))
        return masks

    return segment


def traced_run(
    frames: int = 30,
    width: int = 320,
    height: int = 240,
    walkers: int = 4,
    config: TrackerConfig = SCENE_CONFIG,
    depth_noise_m: float = 0.0,
    seed: int = 0,
) -> TracedRun:
    """Render the scene and run GraspTracker(config, trace=True) over it."""
    rng = np.random.default_rng(seed)
    cast = default_walkers(walkers)
    camera = Camera.from_fov(width, height, 70.0)
    tracker = GraspTracker(config, trace=True)
    embeddings = rng.normal(size=(len(cast), 16))
    out = []
    for index in range(1, frames + 1):
        image, depth, owner, boxes = render(cast, index, width, height, rng, depth_noise_m)
        full_masks = [owner == i for i in range(len(cast))]
        visible = np.array([m.any() for m in full_masks], bool)
        clipped = np.clip(boxes, 0, [width, height, width, height])
        keep = visible & (clipped[:, 2] - clipped[:, 0] > 2) & (clipped[:, 3] - clipped[:, 1] > 2)
        scores = np.array(
            [0.45 if w.low_score_frames[0] <= index < w.low_score_frames[1] else 0.9 for w in cast]
        )
        jitter = rng.normal(0.0, 0.5, clipped.shape)
        dets = np.concatenate([clipped + jitter, scores[:, None]], axis=1)[keep]
        noisy_embeddings = embeddings[keep] + rng.normal(0.0, 0.05, (int(keep.sum()), 16))
        inputs = FrameInputs(
            detections=dets,
            depth=depth,
            depth_unit="m",
            masks=[InstanceMask.from_full(m) for m, k in zip(full_masks, keep, strict=True) if k],
            embeddings=noisy_embeddings,
            camera=camera,
            segment_boxes=prompt_segmenter(owner),
        )
        out.append(TracedFrame(index, inputs, image, tracker.update(inputs)))
    sequence = SequenceInfo(
        name="synthetic-walkers", length=frames, width=width, height=height, frame_rate=30.0
    )
    return TracedRun(sequence, camera, config, out)
