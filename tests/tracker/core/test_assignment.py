"""Assignment policies: OC-SORT's shortcut, solver, gate, and the order of unmatched rows."""

from __future__ import annotations

import numpy as np

from tracker.assignment import associate_first_stage, associate_leftover, solve


def test_solve_maximises_similarity() -> None:
    sim = np.array([[0.9, 0.8], [0.85, 0.1]])
    np.testing.assert_array_equal(solve(sim), [[0, 1], [1, 0]])
    np.testing.assert_array_equal(solve(np.array([[0.5], [0.9], [0.1]])), [[1, 0]])
    assert solve(np.zeros((0, 3))).shape == (0, 2)


def test_one_hit_per_row_and_column_takes_pairs_directly() -> None:
    geometric = np.array([[0.8, 0.0], [0.0, 0.5]])
    total = np.array([[-5.0, 9.0], [9.0, -5.0]])  # the solver would pick the other pairs
    result = associate_first_stage(geometric, total, 0.3)
    assert result.shortcut
    np.testing.assert_array_equal(result.matches, [[0, 0], [1, 1]])


def test_gate_rejects_solver_pairs_below_threshold_and_orders_unmatched() -> None:
    """Rows 0 and 2 compete for column 0; row 1 is assigned column 1 with IoU 0.1 < 0.3 and is gated.
    Unmatched rows: the unassigned ones ascending, then the gated ones (OC-SORT's birth order)."""
    geometric = np.array([[0.6, 0.0], [0.0, 0.1], [0.5, 0.0]])
    total = geometric.copy()
    result = associate_first_stage(geometric, total, 0.3)
    assert not result.shortcut
    np.testing.assert_array_equal(result.matches, [[0, 0]])
    np.testing.assert_array_equal(result.rejected, [[1, 1]])
    np.testing.assert_array_equal(result.unmatched_rows, [2, 1])
    np.testing.assert_array_equal(result.unmatched_cols, [1])


def test_no_tracks_leaves_every_detection_unmatched_in_order() -> None:
    result = associate_first_stage(np.zeros((3, 0)), np.zeros((3, 0)), 0.3)
    np.testing.assert_array_equal(result.unmatched_rows, [0, 1, 2])
    assert result.matches.shape == (0, 2)


def test_leftover_stage_runs_only_above_threshold_and_keeps_pairs_at_it() -> None:
    kept, rejected = associate_leftover(np.array([[0.3, 0.1]]), 0.3)
    assert kept.shape == (0, 2) and rejected.shape == (0, 2)  # max must exceed the threshold to run
    kept, rejected = associate_leftover(np.array([[0.31, 0.0], [0.0, 0.3]]), 0.3)
    np.testing.assert_array_equal(kept, [[0, 0], [1, 1]])  # 0.3 itself is kept (gate is < threshold)
    kept, rejected = associate_leftover(np.array([[0.5, 0.0], [0.0, 0.2]]), 0.3)
    np.testing.assert_array_equal(kept, [[0, 0]])
    np.testing.assert_array_equal(rejected, [[1, 1]])
