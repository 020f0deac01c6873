"""HOTA and its sub-metrics on hand-computed cases (TrackEval's semantics, derivations inline).

The gt box is (0, 0, 10, 10), area 100; a tracker box (0, 0, 10, h) inside it has IoU h / 10.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers.metrics_cases import evaluate
from tracker.metrics import ALPHAS

GT_BOX = (0, 0, 10, 10)
FAR = (50, 50, 10, 10)


def test_alphas_are_trackevals() -> None:
    assert len(ALPHAS) == 19
    assert ALPHAS[0] == 0.05 and ALPHAS[9] == 0.5
    assert ALPHAS[2] == 0.15000000000000002  # np.arange's rounding, kept: thresholds are compared to it


def test_two_tracker_ids_on_one_object_halve_association() -> None:
    # gt 1 in frames 1-4, tracker 10 on it in 1-2 and 20 in 3-4, IoU 1. Every alpha: TP 4, DetA 1.
    # Pair (1, 10): 2 matches, Jaccard 2 / (4 + 2 - 2) = 0.5; (1, 20) likewise: AssA = (2 * 0.5 + 2 * 0.5) / 4
    # = 0.5, HOTA = sqrt(0.5). AssRe = (2 * 2/4 + 2 * 2/4) / 4 = 0.5, AssPr = (2 * 2/2 + 2 * 2/2) / 4 = 1.
    gt = [(f, 1, *GT_BOX) for f in range(1, 5)]
    results = [(f, 10 if f <= 2 else 20, *GT_BOX) for f in range(1, 5)]
    m = evaluate(gt, results, length=4)
    assert m["DetA"] == 1.0 and m["DetRe"] == 1.0 and m["DetPr"] == 1.0
    assert m["AssA"] == pytest.approx(0.5, abs=1e-15)
    assert m["AssRe"] == pytest.approx(0.5, abs=1e-15)
    assert m["AssPr"] == pytest.approx(1.0, abs=1e-15)
    assert m["HOTA"] == pytest.approx(math.sqrt(0.5), abs=1e-15)
    assert m["OWTA"] == pytest.approx(math.sqrt(0.5), abs=1e-15)
    assert m["LocA"] == 1.0
    np.testing.assert_array_equal(m.per_alpha["HOTA_TP"], np.full(19, 4.0))


def test_localisation_threshold_uses_eps() -> None:
    # One pair at IoU 0.6. ALPHAS[11] is 0.6000000000000001, and 0.6 >= it - eps, so 12 alphas (0.05..0.6)
    # are TP (HOTA 1, LocA 0.6) and 7 are a miss plus an FP (HOTA 0, LocA 1 as TrackEval's 1e-10 floors
    # give for no TP). Means: HOTA 12/19, LocA (12 * 0.6 + 7) / 19; alpha 0.05: HOTA(0) 1, LocA(0) 0.6.
    m = evaluate([(1, 1, *GT_BOX)], [(1, 10, 0, 0, 10, 6)], length=1)
    expected_tp = np.array([1.0] * 12 + [0.0] * 7)
    np.testing.assert_array_equal(m.per_alpha["HOTA_TP"], expected_tp)
    np.testing.assert_array_equal(m.per_alpha["HOTA_FN"], 1 - expected_tp)
    np.testing.assert_array_equal(m.per_alpha["HOTA_FP"], 1 - expected_tp)
    assert m["HOTA"] == pytest.approx(12 / 19, abs=1e-15)
    assert m["DetA"] == pytest.approx(12 / 19, abs=1e-15)
    assert m["LocA"] == pytest.approx((12 * 0.6 + 7) / 19, abs=1e-15)
    assert (m["HOTA(0)"], m["LocA(0)"]) == (1.0, 0.6)
    assert m["HOTALocA(0)"] == 0.6


def test_iou_exactly_half_is_a_match_up_to_alpha_half() -> None:
    # IoU 0.5: TP for the 10 alphas 0.05..0.5, not at 0.55.
    m = evaluate([(1, 1, *GT_BOX)], [(1, 10, 0, 0, 10, 5)], length=1)
    np.testing.assert_array_equal(m.per_alpha["HOTA_TP"], np.array([1.0] * 10 + [0.0] * 9))


def test_global_alignment_breaks_a_per_frame_tie() -> None:
    # Frames 1-3: gt A tracked by a, gt B (far) by b. Frame 4: only A, with a and b both exactly on it.
    # Global alignment: A-a overlaps 3 + 1/2 (frame 4's IoU shared between a and b), Jaccard
    # 3.5 / (4 + 4 - 3.5) = 0.78 against A-b 0.5 / (4 + 4 - 0.5) = 0.07, so frame 4 matches A-a; b is an FP.
    # TP 7, FP 1: DetA 7/8. AssA = (4 * 4/(4+4-4) + 3 * 3/(3+4-3)) / 7 = 6.25 / 7; HOTA = sqrt(6.25 / 8).
    # AssRe = (4 * 4/4 + 3 * 3/3) / 7 = 1; AssPr = (4 * 4/4 + 3 * 3/4) / 7 = 6.25 / 7.
    gt = [(f, 1, *GT_BOX) for f in range(1, 5)] + [(f, 2, *FAR) for f in range(1, 4)]
    results = [(f, 10, *GT_BOX) for f in range(1, 4)] + [(f, 20, *FAR) for f in range(1, 4)]
    for tied in ([(4, 20, *GT_BOX), (4, 10, *GT_BOX)], [(4, 10, *GT_BOX), (4, 20, *GT_BOX)]):
        m = evaluate(gt, results + tied, length=4)
        assert m["DetA"] == pytest.approx(7 / 8, abs=1e-15)
        assert m["AssA"] == pytest.approx(6.25 / 7, abs=1e-15)
        assert m["AssRe"] == pytest.approx(1.0, abs=1e-15)
        assert m["AssPr"] == pytest.approx(6.25 / 7, abs=1e-15)
        assert m["HOTA"] == pytest.approx(math.sqrt(6.25 / 8), abs=1e-15)


def test_empty_tracker() -> None:
    # Nothing to match: FN = 3 at every alpha, all scores 0, LocA 1 (TrackEval's convention).
    m = evaluate([(1, 1, *GT_BOX), (2, 1, *GT_BOX), (2, 2, *FAR)], [], length=2)
    np.testing.assert_array_equal(m.per_alpha["HOTA_FN"], np.full(19, 3.0))
    assert (m["HOTA"], m["DetA"], m["AssA"], m["DetRe"], m["OWTA"]) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert (m["LocA"], m["LocA(0)"], m["HOTA(0)"], m["HOTALocA(0)"]) == (1.0, 1.0, 0.0, 0.0)


def test_empty_gt() -> None:
    m = evaluate([], [(1, 3, *GT_BOX), (1, 4, *FAR)], length=1)
    np.testing.assert_array_equal(m.per_alpha["HOTA_FP"], np.full(19, 2.0))
    assert (m["HOTA"], m["DetPr"], m["LocA"]) == (0.0, 0.0, 1.0)


def test_frame_without_boxes_changes_nothing() -> None:
    # Frames 1 and 3 tracked exactly by id 10, frame 2 empty, one FP (11) in frame 3: TP 2, FP 1 -> DetA 2/3,
    # DetPr 2/3, DetRe 1; the single pair (1, 10): 2 / (2 + 2 - 2) = 1 -> AssA 1, HOTA sqrt(2/3).
    gt = [(1, 1, *GT_BOX), (3, 1, *GT_BOX)]
    results = [(1, 10, *GT_BOX), (3, 10, *GT_BOX), (3, 11, *FAR)]
    m = evaluate(gt, results, length=3)
    assert m["DetA"] == pytest.approx(2 / 3, abs=1e-15)
    assert m["DetPr"] == pytest.approx(2 / 3, abs=1e-15)
    assert (m["DetRe"], m["AssA"]) == (1.0, 1.0)
    assert m["HOTA"] == pytest.approx(math.sqrt(2 / 3), abs=1e-15)
