"""Noisy detections made from ground truth: jittered boxes, misses under occlusion, false positives, scores.

The model follows what public MOT detectors do: boxes cover the full extent of a person (trained on
amodal ground truth), their edges wobble in proportion to the box size and more so when the person is
partly hidden; the less of a person is visible, the likelier it is missed and the lower its score, so
partly occluded people land in BYTE's low-score band (0.1-0.6); people only a few tens of pixels tall
are missed more; a few false positives of plausible person size appear where nobody stands.

Every frame draws from its own random stream (seed, stream, frame), so a frame's detections do not
depend on which frames were rendered before it, and the same scenario and seed give identical output.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tracker.cues import iou2d
from tracker.io.synthetic.render import FrameAnnotations
from tracker.io.synthetic.scene import CameraRig

DETECTION_STREAM = 2
FALSE_POSITIVE_STREAM = 3


@dataclass(frozen=True)
class DetectionNoise:
    """Settings of the detection noise model (fractions are of the box's width or height)."""

    edge_jitter: float = 0.03
    """Standard deviation of each box edge, as a fraction of the box width (x edges) or height (y edges)."""
    occlusion_jitter_gain: float = 2.0
    """Edge jitter grows by (1 + gain * (1 - visibility)): partly hidden people get sloppier boxes."""
    base_miss_rate: float = 0.08
    """Probability of missing a fully visible, large person (a light detector: YOLOX-nano found 64% of
    the people on a crowded MOT frame, see the shared data README)."""
    occlusion_onset: float = 0.65
    """Visibility below which the miss probability starts rising towards 1 (reached at visibility 0)."""
    occlusion_miss_exponent: float = 1.5
    """Shape of that rise: miss = base + (1 - base) * ((onset - visibility) / onset) ** exponent."""
    small_height_px: float = 30.0
    """People whose visible box is shorter than this are missed more, in proportion to the shortfall."""
    false_positives_per_frame: float = 0.25
    """Mean number of false positives per frame (Poisson)."""
    score_noise: float = 0.06
    """Standard deviation of the score around its visibility and size model."""

    def describe(self) -> dict[str, Any]:
        return asdict(self)


def miss_probability(
    visibility: np.ndarray, visible_height_px: np.ndarray, noise: DetectionNoise
) -> np.ndarray:
    """Probability (n,) that the detector misses each person."""
    onset = noise.occlusion_onset
    hidden = np.clip((onset - visibility) / onset, 0.0, 1.0) ** noise.occlusion_miss_exponent
    miss = noise.base_miss_rate + (1.0 - noise.base_miss_rate) * hidden
    small = np.clip(1.0 - visible_height_px / noise.small_height_px, 0.0, 1.0)
    return np.where(visibility > 0.0, miss + (1.0 - miss) * small, 1.0)


def expected_score(visibility: np.ndarray, height_px: np.ndarray) -> np.ndarray:
    """Mean detection score (n,): high for visible, large people; 0.3-0.6 for half-hidden ones."""
    size = np.clip(height_px / 100.0, 0.55, 1.0)
    return 0.2 + 0.75 * np.clip(visibility, 0.0, 1.0) ** 0.8 * size


def _clip_boxes(boxes: np.ndarray, width: int, height: int) -> np.ndarray:
    return np.clip(boxes, 0.0, [width, height, width, height])


def false_positives(
    gt_boxes: np.ndarray, rig: CameraRig, noise: DetectionNoise, seed: int, frame: int
) -> np.ndarray:
    """(k, 5) person-sized boxes standing on empty ground, with scores spread over 0.1-0.7."""
    rng = np.random.default_rng([seed, FALSE_POSITIVE_STREAM, frame])
    wanted = int(rng.poisson(noise.false_positives_per_frame))
    if wanted == 0:
        return np.empty((0, 5))
    candidates = 8 * wanted
    columns = rng.uniform(0.0, rig.width, candidates)
    forward = rng.uniform(5.0, 22.0, candidates)
    height_m = rng.uniform(1.5, 1.9, candidates)
    aspect = rng.uniform(0.3, 0.5, candidates)
    scores = rng.uniform(0.1, 0.7, candidates)
    # Ground X under each sampled column: X = (u - cx) * z / f, z the camera depth of (0, Y, 0).
    depth = rig.to_camera(np.stack([np.zeros(candidates), forward, np.zeros(candidates)], axis=1))[:, 2]
    x = (columns - rig.camera.cx) * depth / rig.focal_px
    feet = rig.camera.project(rig.to_camera(np.stack([x, forward, np.zeros(candidates)], axis=1)))
    heads = rig.camera.project(rig.to_camera(np.stack([x, forward, height_m], axis=1)))
    box_height = feet[:, 1] - heads[:, 1]
    half_width = 0.5 * aspect * box_height
    boxes = np.stack([feet[:, 0] - half_width, heads[:, 1], feet[:, 0] + half_width, feet[:, 1]], axis=1)
    inside = (
        (boxes[:, 0] >= 0) & (boxes[:, 1] >= 0) & (boxes[:, 2] <= rig.width) & (boxes[:, 3] <= rig.height)
    )
    empty = iou2d(boxes, gt_boxes).max(axis=1, initial=0.0) < 0.05
    keep = np.flatnonzero(inside & empty)[:wanted]
    return np.concatenate([boxes[keep], scores[keep, None]], axis=1)


def synthetic_detections(
    annotations: FrameAnnotations, rig: CameraRig, noise: DetectionNoise, seed: int, frame: int
) -> np.ndarray:
    """(N, 5) x1, y1, x2, y2, score for one frame, highest score first (as detectors report them)."""
    rng = np.random.default_rng([seed, DETECTION_STREAM, frame])
    count = annotations.ids.size
    # Draw every random number for every person up front: the stream does not depend on who is missed.
    draw_miss = rng.uniform(size=count)
    draw_edges = rng.standard_normal((count, 4))
    draw_score = rng.standard_normal(count)
    gt = annotations.boxes
    visibility = annotations.visibility
    in_image = _clip_boxes(gt, rig.width, rig.height)
    visible_height = in_image[:, 3] - in_image[:, 1]
    size = np.stack([gt[:, 2] - gt[:, 0], gt[:, 3] - gt[:, 1]], axis=1)
    sigma = (
        noise.edge_jitter
        * np.tile(size, 2)
        * (1.0 + noise.occlusion_jitter_gain * (1.0 - visibility))[:, None]
    )
    boxes = _clip_boxes(gt + sigma * draw_edges, rig.width, rig.height)
    scores = np.clip(expected_score(visibility, visible_height) + noise.score_noise * draw_score, 0.02, 0.99)
    detected = (draw_miss >= miss_probability(visibility, visible_height, noise)) & (
        (boxes[:, 2] - boxes[:, 0] >= 2.0) & (boxes[:, 3] - boxes[:, 1] >= 4.0)
    )
    found = np.concatenate([boxes[detected], scores[detected, None]], axis=1)
    every = np.concatenate([found, false_positives(gt, rig, noise, seed, frame)], axis=0)
    return every[np.argsort(-every[:, 4], kind="stable")]
