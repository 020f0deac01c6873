"""`--depth synthetic-mono`: each monocular effect measured on a rendered frame of the demo scenario, the
per-frame [0, 255] scaling, and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from tracker.io.sequence import FrameContext
from tracker.io.synthetic import load_scenario
from tracker.perception import synthetic_mono as mono
from tracker.perception.depth_anything import inverted_minmax

FRAME = 30


@pytest.fixture(scope="module")
def demo():
    return load_scenario("demo", seed=0, frames=40)


def estimate(sequence, noise: float, frame: int = FRAME, seed: int = 0) -> np.ndarray:
    provider = mono.SyntheticMonoDepth(sequence, noise=noise, seed=seed)
    return provider.estimate(FrameContext(sequence, frame), np.empty((0, 5)))


def test_noise_zero_is_the_exact_inverse_depth_scaled_to_0_255(demo) -> None:
    exact = demo.depth(FRAME)
    disparity = np.where(np.isfinite(exact), 1.0 / exact, 0.0).astype(np.float32)
    np.testing.assert_array_equal(estimate(demo, 0.0), inverted_minmax(disparity))
    relative = estimate(demo, 0.0)
    assert relative.min() == 0.0 and relative.max() == 255.0
    assert (relative[~np.isfinite(exact)] == 255.0).all()  # the sky is the farthest, as an estimator sees it
    assert np.isfinite(relative).all()


def _edge_width(row: np.ndarray, near: float, far: float) -> int:
    """Pixels of a row strictly between the near and the far side's values (10 % margins)."""
    low, high = min(near, far), max(near, far)
    margin = 0.1 * (high - low)
    return int(((row > low + margin) & (row < high - margin)).sum())


def test_boundaries_bleed_over_a_few_pixels(demo) -> None:
    """Across a person's silhouette edge the exact map jumps in one pixel; at noise 1 (blur sigma 1.5 px)
    the transition spans several pixels, wider at noise 2."""
    ids = demo.frame(FRAME).instance_ids
    row = int(np.flatnonzero((ids > 0).any(axis=1))[len(np.flatnonzero((ids > 0).any(axis=1))) // 2])
    cols = np.flatnonzero(ids[row] > 0)
    edge = int(cols[0])
    window = slice(edge - 12, edge + 6)
    widths = []
    for noise in (0.0, 1.0, 2.0):
        values = estimate(demo, noise)[row, window].astype(np.float64)
        widths.append(_edge_width(values, values[-1], values[0]))
    assert widths[0] <= 1 and widths[1] >= 2 and widths[2] > widths[1]


def test_the_smooth_error_field_is_smooth_and_unit_variance() -> None:
    field = mono.smooth_field((240, 320), 32, np.random.default_rng(0))
    assert abs(field.mean()) < 1e-5 and field.std() == pytest.approx(1.0, abs=1e-5)
    near = np.corrcoef(field[:, :-4].ravel(), field[:, 4:].ravel())[0, 1]
    far = np.corrcoef(field[:, :-160].ravel(), field[:, 160:].ravel())[0, 1]
    assert near > 0.9 and abs(far) < 0.5


def test_pixel_noise_grows_with_the_level(demo) -> None:
    """Roughness (mean absolute difference of horizontal neighbours) rises with the level."""
    rough = [float(np.abs(np.diff(estimate(demo, n), axis=1)).mean()) for n in (0.0, 1.0, 4.0)]
    assert rough[0] < rough[1] < rough[2]


def test_scale_and_shift_drift_vanish_in_the_per_frame_scaling(demo) -> None:
    """The paper's [0, 255] scaling removes any a * disparity + b: only the curve drift survives."""
    drift = mono._drift_paths([0, 0], 40, 1.0)
    no_affine = drift.copy()
    no_affine[:, 1:] = 0.0
    exact = demo.depth(FRAME)
    with_affine = mono.monocular_depth(exact, FRAME, [0, 0], 1.0, drift)
    without = mono.monocular_depth(exact, FRAME, [0, 0], 1.0, no_affine)
    np.testing.assert_allclose(with_affine, without, atol=2e-3)
    assert np.abs(drift[:, 1]).max() > 0.01  # the drift itself is there
    # The curve drift is mean-reverting: bounded, and it changes the map.
    log_gamma = mono._drift_paths([0, 0], 2000, 1.0)[:, 0]
    assert 0.01 < np.abs(log_gamma).max() < 0.5
    no_curve = drift.copy()
    no_curve[:, 0] = 0.0
    assert not np.allclose(mono.monocular_depth(exact, FRAME, [0, 0], 1.0, no_curve), without, atol=0.5)


def test_deterministic_per_seed_and_independent_of_order(demo) -> None:
    first = estimate(demo, 1.0, FRAME)
    provider = mono.SyntheticMonoDepth(demo, noise=1.0)
    for frame in range(1, FRAME):
        provider.estimate(FrameContext(demo, frame), np.empty((0, 5)))
    np.testing.assert_array_equal(provider.estimate(FrameContext(demo, FRAME), np.empty((0, 5))), first)
    assert not np.array_equal(estimate(demo, 1.0, FRAME, seed=1), first)


def test_the_description_names_every_effect(demo) -> None:
    described = mono.SyntheticMonoDepth(demo, noise=2.0).describe()
    assert described["unit"] == "relative255" and described["noise"] == 2.0
    for key in ("blur_sigma_px", "smooth_error", "pixel_error", "curve_drift", "scale_drift", "shift_drift"):
        assert key in described
    assert described != mono.SyntheticMonoDepth(demo, noise=1.0).describe()


@pytest.mark.parametrize("bad", [-0.5, float("nan"), 11.0])
def test_the_level_must_be_sane(demo, bad: float) -> None:
    with pytest.raises(ValueError, match="monocular depth noise"):
        mono.SyntheticMonoDepth(demo, noise=bad)
