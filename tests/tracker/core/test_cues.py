"""Association cues: hand-computed values and properties (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracker.cues import (
    adaptive_appearance_weight,
    direction_cost,
    iou2d,
    motion_points,
    occlusion_scores,
    unit_direction,
)


def test_iou2d_hand_values() -> None:
    a = np.array([[0.0, 0.0, 10.0, 10.0]])
    b = np.array(
        [[0.0, 0.0, 10.0, 10.0], [5.0, 0.0, 15.0, 10.0], [20.0, 20.0, 30.0, 30.0], [0.0, 0.0, 5.0, 5.0]]
    )
    np.testing.assert_allclose(iou2d(a, b), [[1.0, 50.0 / 150.0, 0.0, 25.0 / 100.0]])


def test_iou2d_placeholder_box_is_zero_not_nan() -> None:
    placeholder = np.array([[-1.0, -1.0, -1.0, -1.0]])
    assert iou2d(np.array([[0.0, 0.0, 5.0, 5.0]]), placeholder)[0, 0] == 0.0


boxes = st.lists(
    st.tuples(st.floats(0, 100), st.floats(0, 100), st.floats(1, 50), st.floats(1, 50)),
    min_size=1,
    max_size=6,
).map(lambda rows: np.array([[x, y, x + w, y + h] for x, y, w, h in rows]))


@given(boxes, boxes)
@settings(max_examples=60, deadline=None)
def test_iou2d_symmetric_and_bounded(a: np.ndarray, b: np.ndarray) -> None:
    m = iou2d(a, b)
    np.testing.assert_allclose(m, iou2d(b, a).T, atol=1e-12)
    assert ((m >= 0) & (m <= 1 + 1e-12)).all()


def test_direction_cost_hand_values() -> None:
    """A track moving right (velocity (dy, dx) = (0, 1)); detections right, up and left of its last box."""
    prev = np.array([[0.0, 0.0, 10.0, 10.0, 0.9]])
    dets = np.array([[10.0, 0.0, 20.0, 10.0], [0.0, -10.0, 10.0, 0.0], [-10.0, 0.0, 0.0, 10.0]])
    scores = np.array([1.0, 0.5, 1.0])
    cost = direction_cost(
        motion_points(dets, None, 1.0),
        motion_points(prev[:, :4], None, 1.0),
        np.array([True]),
        np.array([[0.0, 1.0]]),
        scores,
        inertia=0.2,
    )
    # angle 0 -> (pi/2 - 0)/pi = 0.5; angle pi/2 -> 0; angle pi -> -0.5; times inertia and score. The
    # +1e-6 in OC-SORT's norms keeps cos just below 1, and arccos is steep there: about 3e-4 off.
    np.testing.assert_allclose(cost[:, 0], [0.5 * 0.2 * 1.0, 0.0, -0.5 * 0.2 * 1.0], atol=1e-4)


def test_direction_cost_ignores_tracks_without_previous_observation() -> None:
    cost = direction_cost(
        np.array([[5.0, 5.0]]),
        np.array([[-1.0, -1.0]]),
        np.array([False]),
        np.array([[1.0, 0.0]]),
        np.array([0.9]),
        0.2,
    )
    assert cost[0, 0] == 0.0


@given(
    st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200)), min_size=1, max_size=5),
    st.lists(
        st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(-1, 1), st.floats(-1, 1)),
        min_size=1,
        max_size=5,
    ),
    st.floats(0.5, 30.0),
)
@settings(max_examples=80, deadline=None)
def test_docm_equals_ocm_at_constant_depth(dets, tracks, depth_m) -> None:
    """With no depth change, the 3D (u, v, d) cost is exactly OC-SORT's 2D cost."""
    det_yx = np.array(dets)
    prev_yx = np.array([t[:2] for t in tracks])
    vel2 = np.array([t[2:] for t in tracks])
    norms = np.linalg.norm(vel2, axis=1, keepdims=True)
    vel2 = np.where(norms > 1e-9, vel2 / np.maximum(norms, 1e-12), 0.0)
    vel3 = np.concatenate([vel2, np.zeros((len(tracks), 1))], axis=1)
    depth_col = lambda n: np.full((n, 1), depth_m)  # noqa: E731
    scores = np.linspace(0.6, 1.0, len(dets))
    valid = np.ones(len(tracks), bool)
    cost2 = direction_cost(det_yx, prev_yx, valid, vel2, scores, 0.2)
    cost3 = direction_cost(
        np.hstack([det_yx, depth_col(len(dets))]),
        np.hstack([prev_yx, depth_col(len(tracks))]),
        valid,
        vel3,
        scores,
        0.2,
    )
    np.testing.assert_array_equal(cost2, cost3)


def test_docm_sees_depth_motion() -> None:
    """Moving away from the camera: a detection farther (same pixel place) agrees, a nearer one does not."""
    prev = np.array([[0.0, 0.0, 5.0]])
    velocity = unit_direction(np.array([0.0, 0.0, 4.0]), np.array([0.0, 0.0, 5.0]))[None, :]
    dets = np.array([[0.0, 0.0, 6.0], [0.0, 0.0, 4.0]])
    cost = direction_cost(dets, prev, np.array([True]), velocity, np.array([1.0, 1.0]), 1.0)
    assert cost[0, 0] == pytest.approx(0.5, abs=2e-3) and cost[1, 0] == pytest.approx(-0.5, abs=2e-3)


def test_unit_direction_ignores_missing_depth() -> None:
    np.testing.assert_allclose(
        unit_direction(np.array([0.0, 0.0, np.nan]), np.array([3.0, 4.0, 7.0])), [0.6, 0.8, 0.0], atol=1e-6
    )


def test_adaptive_weight_hand_values() -> None:
    """Deep OC-SORT: W = w + min(top1 - top2, cap)/2 per row + the same per column."""
    sim = np.array([[0.9, 0.1], [0.2, 0.6]])
    w = adaptive_appearance_weight(sim, 2.2, 1.7)
    row_bonus = np.array([0.8, 0.4]) / 2
    col_bonus = np.array([0.7, 0.5]) / 2
    np.testing.assert_allclose(w, 2.2 + row_bonus[:, None] + col_bonus[None, :])
    capped = adaptive_appearance_weight(sim, 1.0, 0.3)
    np.testing.assert_allclose(capped, 1.0 + 0.15 + 0.15)


def test_adaptive_weight_single_candidate_has_no_bonus() -> None:
    np.testing.assert_allclose(adaptive_appearance_weight(np.array([[0.7]]), 2.2, 1.7), [[2.2]])
    np.testing.assert_allclose(adaptive_appearance_weight(np.array([[0.7, 0.2]]), 2.0, 1.0), [[2.25, 2.25]])


def test_occlusion_score_needs_overlap_and_a_nearer_object() -> None:
    overlap = np.array([[1.0, 0.7, 0.65], [0.7, 1.0, 0.1], [0.65, 0.1, 1.0]])
    depths = np.array([8.0, 5.0, 3.0])
    scores, occluder = occlusion_scores(overlap, depths, 0.6)
    # 0 is behind 1 (0.7) and 2 (0.65): the larger overlap counts; 1 and 2 have no nearer overlapping box.
    np.testing.assert_allclose(scores, [0.7, 0.0, 0.0])
    np.testing.assert_array_equal(occluder, [1, -1, -1])
    # At exactly the threshold there is no occlusion (strict >), and unknown depth never occludes.
    scores, _ = occlusion_scores(np.array([[1.0, 0.6], [0.6, 1.0]]), np.array([5.0, 3.0]), 0.6)
    assert scores.tolist() == [0.0, 0.0]
    scores, _ = occlusion_scores(overlap, np.array([8.0, math.nan, 3.0]), 0.6)
    np.testing.assert_allclose(scores, [0.65, 0.0, 0.0])
