"""`--depth synthetic-mono`: a scenario's exact depth turned into what a monocular estimator gives.

Depth Anything V2 predicts relative inverse depth (disparity), right up to an unknown scale and shift
that change from frame to frame, blurred across object boundaries and with errors that vary smoothly
over the image; the paper scales it linearly to [0, 255] per frame. This provider applies each of those
effects to the exact depth, in this order, every one of them scaled by one `noise` level (0 = none of
them, 1 = the defaults below, which look like ViT-S/B on street footage; 4 is clearly broken):

1. disparity = 1 / z; the sky (no surface) has disparity 0, as an estimator sees it: infinitely far.
2. boundary bleeding: a Gaussian blur of the disparity, sigma BLUR_SIGMA_PX * noise pixels, so near
   and far objects bleed into each other over a few pixels at every occlusion boundary.
3. smooth error: disparity * exp(SMOOTH_ERROR * noise * F), F a unit-variance random field smooth over
   SMOOTH_SCALE_PX pixels, new every frame (about 5 % at noise 1).
4. pixel error: * (1 + PIXEL_ERROR * noise * N(0, 1)) per pixel.
5. a drifting response curve: disparity ** gamma_t, log gamma_t an AR(1) process (memory CURVE_MEMORY
   per frame, step CURVE_DRIFT * noise), so that relative distances stretch and shrink over time.
6. scale and shift drift: a_t * disparity + b_t, log a_t and b_t (in units of the frame's median
   disparity) random walks with steps SCALE_DRIFT * noise and SHIFT_DRIFT * noise per frame.
7. the paper's scaling: inverted min-max to [0, 255] per frame, larger = farther (depth_anything.py).

The per-frame scaling removes step 6 exactly, as it removes the real estimator's scale and shift: what
survives is the curve drift, the jitter of each frame's extremes and the local errors. Deterministic
per (scenario seed, provider seed, frame): every frame draws from its own random stream, and the drifts
are sums of per-frame steps, so frame t's map does not depend on which frames were estimated before.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from tracker.depth_units import DepthUnit
from tracker.io.sequence import FrameContext
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.perception.depth_anything import inverted_minmax
from tracker.perception.synthetic import SyntheticProvider

BLUR_SIGMA_PX = 1.5
SMOOTH_ERROR = 0.05
SMOOTH_SCALE_PX = 32
PIXEL_ERROR = 0.01
CURVE_DRIFT = 0.01
CURVE_MEMORY = 0.98
SCALE_DRIFT = 0.02
SHIFT_DRIFT = 0.01
FIELD_STREAM, PIXEL_STREAM, DRIFT_STREAM = 11, 12, 13
"""Random stream ids (each noisy quantity has its own, as in io/synthetic/detections.py)."""


class SyntheticMonoDepth(SyntheticProvider):
    """Monocular-like relative depth of a synthetic scenario (see the module docstring).

    noise: the level every effect is scaled by (0: exact inverse depth, scaled to [0, 255]; 1: default).
    seed: the provider's own seed, beside the scenario's (other noise, same scene).
    """

    role = "depth"
    unit: DepthUnit = "relative255"
    uses_detections = False

    def __init__(self, sequence: SyntheticSequence, *, noise: float = 1.0, seed: int = 0) -> None:
        super().__init__(sequence)
        if not (math.isfinite(noise) and 0.0 <= noise <= 10.0):
            raise ValueError(f"monocular depth noise must be in [0, 10], got {noise}")
        self.noise = float(noise)
        self.seed = int(seed)
        self._drift = _drift_paths(self._streams_seed(), sequence.info.length, self.noise)

    def _streams_seed(self) -> list[int]:
        return [self.sequence.seed, self.seed]

    def _settings(self) -> dict[str, Any]:
        return {
            "unit": self.unit,
            "model": "monocular-like",
            "noise": self.noise,
            "seed": self.seed,
            "blur_sigma_px": BLUR_SIGMA_PX,
            "smooth_error": SMOOTH_ERROR,
            "smooth_scale_px": SMOOTH_SCALE_PX,
            "pixel_error": PIXEL_ERROR,
            "curve_drift": CURVE_DRIFT,
            "curve_memory": CURVE_MEMORY,
            "scale_drift": SCALE_DRIFT,
            "shift_drift": SHIFT_DRIFT,
            "conversion": "inverted-minmax",
        }

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        exact = self._render(frame).depth
        return monocular_depth(exact, frame.index, self._streams_seed(), self.noise, self._drift)


def _drift_paths(seed: list[int], length: int, noise: float) -> np.ndarray:
    """(length + 1, 3) per frame: log gamma, log scale, shift; frame t's row sums steps 1..t."""
    paths = np.zeros((length + 1, 3))
    for t in range(1, length + 1):
        step = np.random.default_rng([*seed, DRIFT_STREAM, t]).normal(size=3)
        log_gamma, log_scale, shift = paths[t - 1]
        paths[t] = (
            CURVE_MEMORY * log_gamma + CURVE_DRIFT * noise * step[0],
            log_scale + SCALE_DRIFT * noise * step[1],
            shift + SHIFT_DRIFT * noise * step[2],
        )
    return paths


def smooth_field(shape: tuple[int, int], scale_px: int, rng: np.random.Generator) -> np.ndarray:
    """A unit-variance random field that varies smoothly over about scale_px pixels."""
    height, width = shape
    coarse = rng.normal(
        size=(max(2, math.ceil(height / scale_px) + 1), max(2, math.ceil(width / scale_px) + 1))
    )
    field = cv2.resize(coarse.astype(np.float32), (width, height), interpolation=cv2.INTER_CUBIC)
    std = float(field.std())
    return (field - float(field.mean())) / (std if std > 0 else 1.0)


def monocular_depth(
    exact_m: np.ndarray, frame: int, seed: list[int], noise: float, drift: np.ndarray
) -> np.ndarray:
    """The [0, 255] relative depth of one frame from its exact metric depth (NaN where no surface)."""
    with np.errstate(divide="ignore"):
        disparity = np.where(np.isfinite(exact_m) & (exact_m > 0), 1.0 / exact_m, 0.0).astype(np.float32)
    if noise > 0:
        disparity = cv2.GaussianBlur(disparity, (0, 0), BLUR_SIGMA_PX * noise)
        field = smooth_field(
            disparity.shape, SMOOTH_SCALE_PX, np.random.default_rng([*seed, FIELD_STREAM, frame])
        )
        disparity = disparity * np.exp(np.float32(SMOOTH_ERROR * noise) * field)
        pixel = np.random.default_rng([*seed, PIXEL_STREAM, frame]).normal(size=disparity.shape)
        disparity = disparity * (1.0 + PIXEL_ERROR * noise * pixel).astype(np.float32)
        log_gamma, log_scale, shift = drift[frame]
        disparity = np.maximum(disparity, 0.0) ** np.float32(math.exp(log_gamma))
        median = float(np.median(disparity))
        disparity = np.float32(math.exp(log_scale)) * disparity + np.float32(shift * median)
    return inverted_minmax(disparity.astype(np.float32))
