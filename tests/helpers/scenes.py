"""Hand-built frame inputs for tracker tests: rectangles that move over a depth map with known masks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.masks import InstanceMask

HEIGHT, WIDTH = 240, 320
CAMERA = Camera(fx=300.0, fy=300.0, cx=160.0, cy=120.0)
BACKGROUND_DEPTH_M = 20.0


@dataclass(frozen=True)
class Walker:
    """A rectangle person at a fixed depth moving at a constant pixel velocity."""

    x1: float
    y1: float
    width: float
    height: float
    depth_m: float
    vx: float
    vy: float = 0.0
    depth_rate_m: float = 0.0

    def box(self, frame: int) -> np.ndarray:
        x1 = self.x1 + self.vx * frame
        y1 = self.y1 + self.vy * frame
        return np.array([x1, y1, x1 + self.width, y1 + self.height])

    def depth(self, frame: int) -> float:
        return self.depth_m + self.depth_rate_m * frame


def render(walkers: list[Walker], frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Depth map (float32 m) and id map (0 background, i+1 walker i) with z-buffering."""
    depth = np.full((HEIGHT, WIDTH), BACKGROUND_DEPTH_M, np.float32)
    ids = np.zeros((HEIGHT, WIDTH), np.int32)
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    for index, walker in enumerate(walkers):
        x1, y1, x2, y2 = walker.box(frame)
        inside = (cols + 0.5 >= x1) & (cols + 0.5 < x2) & (rows + 0.5 >= y1) & (rows + 0.5 < y2)
        nearer = inside & (walker.depth(frame) < depth)
        depth[nearer] = walker.depth(frame)
        ids[nearer] = index + 1
    return depth, ids


def frame_inputs(
    walkers: list[Walker], frame: int, scores: np.ndarray | None = None, embeddings: bool = True
) -> FrameInputs:
    """Detections of every walker with its visible mask, exact depth, unit embeddings per walker."""
    depth, ids = render(walkers, frame)
    boxes = np.array([w.box(frame) for w in walkers]).reshape(-1, 4)
    score = np.full(len(walkers), 0.9) if scores is None else scores
    dets = np.concatenate([boxes, score[:, None]], axis=1)
    masks = [InstanceMask.from_full(ids == i + 1) for i in range(len(walkers))]
    rng = np.random.default_rng(7)
    base = rng.normal(size=(len(walkers), 16))
    emb = base + 0.05 * np.random.default_rng(frame).normal(size=base.shape) if embeddings else None

    def segment(prompts: np.ndarray) -> list[InstanceMask]:
        # The walker whose box overlaps a prompt most, cut to the prompt: a box-prompted segmenter.
        out = []
        for prompt in prompts:
            best, best_area = 0, 0.0
            for i, b in enumerate(boxes):
                w = max(0.0, min(b[2], prompt[2]) - max(b[0], prompt[0]))
                h = max(0.0, min(b[3], prompt[3]) - max(b[1], prompt[1]))
                if w * h > best_area:
                    best, best_area = i + 1, w * h
            prompt_mask = InstanceMask.from_box(prompt, (HEIGHT, WIDTH)).to_full((HEIGHT, WIDTH))
            out.append(InstanceMask.from_full((ids == best) & prompt_mask if best else prompt_mask & False))
        return out

    return FrameInputs(dets, depth, "m", masks, emb, CAMERA, segment)
