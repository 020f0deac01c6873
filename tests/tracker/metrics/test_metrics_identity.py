"""Identity (IDF1/IDP/IDR) and Count on hand-computed cases."""

from __future__ import annotations

import pytest

from tests.helpers.metrics_cases import evaluate

A = (0, 0, 10, 10)
B = (50, 0, 10, 10)


def test_global_assignment_beats_greedy() -> None:
    # Frames 1-3: gt 1 with tracker a (10); frames 4-5: gt 1 with b (20); frames 6-8: gt 2 with a.
    # Greedy (1-a, 3 frames) would leave gt 2 unmatched: IDTP 3. Optimal: 1-b (2) + 2-a (3) = 5.
    # IDFN = 8 - 5, IDFP = 8 - 5; IDF1 = 5 / (5 + 1.5 + 1.5) = 5/8.
    gt = [(f, 1, *A) for f in range(1, 6)] + [(f, 2, *B) for f in range(6, 9)]
    results = (
        [(f, 10, *A) for f in (1, 2, 3)] + [(f, 20, *A) for f in (4, 5)] + [(f, 10, *B) for f in (6, 7, 8)]
    )
    m = evaluate(gt, results, length=8)
    assert (m["IDTP"], m["IDFN"], m["IDFP"]) == (5, 3, 3)
    assert (m["IDF1"], m["IDR"], m["IDP"]) == (5 / 8, 5 / 8, 5 / 8)


def test_only_the_best_tracker_id_counts() -> None:
    # gt 1 in frames 1-4, tracker 10 in 1-2, 20 in 3-4: IDTP 2, IDFN 2, IDFP 2, IDF1 2 / (2 + 1 + 1) = 0.5.
    results = [(f, 10 if f <= 2 else 20, *A) for f in range(1, 5)]
    m = evaluate([(f, 1, *A) for f in range(1, 5)], results, length=4)
    assert (m["IDTP"], m["IDFN"], m["IDFP"], m["IDF1"]) == (2, 2, 2, 0.5)


def test_threshold_half_inclusive() -> None:
    assert evaluate([(1, 1, *A)], [(1, 10, 0, 0, 10, 5)], length=1)["IDTP"] == 1
    assert evaluate([(1, 1, *A)], [(1, 10, 0, 0, 10, 4.9)], length=1)["IDTP"] == 0


@pytest.mark.parametrize(
    ("gt", "results", "expected"),
    [
        ([(1, 1, *A), (2, 1, *A)], [], (0, 2, 0)),
        ([], [(1, 5, *A), (1, 6, *B)], (0, 0, 2)),
        ([], [], (0, 0, 0)),
    ],
)
def test_empty_sides(gt: list, results: list, expected: tuple[int, int, int]) -> None:
    m = evaluate(gt, results, length=2)
    assert (m["IDTP"], m["IDFN"], m["IDFP"]) == expected
    assert (m["IDF1"], m["IDR"], m["IDP"]) == (0.0, 0.0, 0.0)


def test_count_fields() -> None:
    gt = [(1, 1, *A), (2, 1, *A), (2, 3, *B)]
    results = [(1, 7, *A), (2, 8, *A), (2, 9, *B), (1, 9, *B)]
    m = evaluate(gt, results, length=2)
    assert (m["Dets"], m["GT_Dets"], m["IDs"], m["GT_IDs"]) == (4, 3, 3, 2)
