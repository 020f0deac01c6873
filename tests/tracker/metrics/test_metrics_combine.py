"""COMBINED_SEQ: TrackEval's combination rule by hand, and properties of combining."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers.metrics_cases import evaluate
from tracker.metrics import SequenceMetrics, combine_sequences

BOX = (0, 0, 10, 10)


def association_case() -> SequenceMetrics:
    # gt 1 in frames 1-4 tracked by 10 then 20 (IoU 1): TP 4 at every alpha, AssA 0.5, LocA 1, IDSW 1,
    # IDTP 2 / IDFN 2 / IDFP 2 (see test_metrics_hota / test_metrics_identity).
    return evaluate(
        [(f, 1, *BOX) for f in range(1, 5)], [(f, 10 if f <= 2 else 20, *BOX) for f in range(1, 5)], 4
    )


def localisation_case() -> SequenceMetrics:
    # One pair at IoU 0.6: TP 1 for the 12 alphas 0.05..0.6 (AssA 1, LocA 0.6 there), a miss + FP above.
    return evaluate([(1, 1, *BOX)], [(1, 10, 0, 0, 10, 6)], 1)


def test_two_sequences_by_hand() -> None:
    combined = combine_sequences([association_case(), localisation_case()])
    low, high = slice(0, 12), slice(12, 19)
    per_alpha = combined.per_alpha
    # Alphas <= 0.6: TP 4 + 1, no FN/FP. AssA weighted by TP: (0.5 * 4 + 1 * 1) / 5 = 0.6, so HOTA sqrt(0.6)
    # (not the mean of the sequences' HOTA); LocA (1 * 4 + 0.6 * 1) / 5 = 0.92.
    np.testing.assert_allclose(per_alpha["HOTA_TP"][low], 5)
    np.testing.assert_allclose(per_alpha["AssA"][low], 0.6, atol=1e-15)
    np.testing.assert_allclose(per_alpha["HOTA"][low], math.sqrt(0.6), atol=1e-15)
    np.testing.assert_allclose(per_alpha["LocA"][low], 0.92, atol=1e-15)
    # Alphas > 0.6: TP 4, FN 1, FP 1: DetA 4/6; AssA (0.5 * 4 + 0 * 0) / 4 = 0.5; LocA (4 * 1 + 0) / 4 = 1.
    np.testing.assert_allclose(per_alpha["DetA"][high], 4 / 6, atol=1e-15)
    np.testing.assert_allclose(per_alpha["AssA"][high], 0.5, atol=1e-15)
    np.testing.assert_allclose(per_alpha["HOTA"][high], math.sqrt(1 / 3), atol=1e-15)
    np.testing.assert_allclose(per_alpha["LocA"][high], 1.0, atol=1e-15)
    assert combined["HOTA"] == pytest.approx((12 * math.sqrt(0.6) + 7 * math.sqrt(1 / 3)) / 19, abs=1e-15)
    # CLEAR from summed counts: TP 5, IDSW 1 -> MOTA (5 - 0 - 1) / 5; MOTP_sum 4 + 0.6; frames 4 + 1.
    assert (combined["CLR_TP"], combined["IDSW"], combined["CLR_Frames"], combined["MT"]) == (5, 1, 5, 2)
    assert combined["MOTA"] == pytest.approx(0.8, abs=1e-15)
    assert combined["MOTP"] == pytest.approx(4.6 / 5, abs=1e-15)
    # Identity from summed counts: IDTP 2 + 1, IDFN 2, IDFP 2 -> IDF1 3 / 5 (the sequences' mean is 0.75).
    assert (combined["IDTP"], combined["IDFN"], combined["IDFP"]) == (3, 2, 2)
    assert combined["IDF1"] == pytest.approx(0.6, abs=1e-15)
    assert (combined["Dets"], combined["GT_Dets"], combined["IDs"], combined["GT_IDs"]) == (5, 5, 3, 2)
    assert len(combined.id_switches) == combined["IDSW"]


def test_combining_recomputes_what_an_empty_sequence_left_out() -> None:
    # A sequence with FPs and no gt reports MOTA 0 and CLR_Frames 0 (TrackEval's early return), but its
    # counts enter the combination, which recomputes MOTA = (0 - 2 - 0) / max(1, 0) = -2, as TrackEval does.
    empty_gt = evaluate([], [(1, 5, *BOX), (2, 5, *BOX)], 2)
    assert empty_gt["MOTA"] == 0.0
    combined = combine_sequences([empty_gt])
    assert (combined["MOTA"], combined["CLR_FP"], combined["CLR_Frames"]) == (-2.0, 2, 0)


rows = st.lists(
    st.tuples(
        st.integers(1, 5),  # frame
        st.integers(1, 4),  # id
        st.integers(0, 12),  # x
        st.integers(0, 12),  # y
        st.integers(1, 8),  # w
        st.integers(1, 8),  # h
    ),
    min_size=1,
    max_size=25,
    # One row per (frame, id), as TrackEval requires.
    unique_by=lambda row: (row[0], row[1]),
)


@settings(max_examples=60, deadline=None)
@given(gt_rows=rows, result_rows=rows)
def test_combining_one_sequence_gives_itself(gt_rows: list, result_rows: list) -> None:
    metrics = evaluate(gt_rows, result_rows, 5)
    combined = combine_sequences([metrics])
    assert combined.keys() == metrics.keys()
    for name in metrics:
        assert combined[name] == pytest.approx(metrics[name], abs=1e-12), name
    for name, values in metrics.per_alpha.items():
        np.testing.assert_allclose(combined.per_alpha[name], values, atol=1e-12, err_msg=name)
    assert combined.id_switches == metrics.id_switches
    assert combined.fragmentations == metrics.fragmentations
    assert len(metrics.id_switches) == metrics["IDSW"]
    assert len(metrics.fragmentations) == metrics["Frag"]


@settings(max_examples=30, deadline=None)
@given(first=st.tuples(rows, rows), second=st.tuples(rows, rows))
def test_combination_is_order_free(first: tuple, second: tuple) -> None:
    a, b = evaluate(*first, 5), evaluate(*second, 5)
    forward, backward = combine_sequences([a, b]), combine_sequences([b, a])
    for name in forward:
        assert forward[name] == pytest.approx(backward[name], abs=1e-12), name


def test_a_fragmentation_event_names_the_gap_and_both_tracks() -> None:
    # GT 1 in frames 1-5: tracked by 7 in 1-2, missed in 3 (track 9 is elsewhere: a frame without any
    # result would not count, as in TrackEval), tracked by 8 in 4-5 (an ID switch with it).
    results = [(f, 7 if f < 3 else 8, *BOX) for f in (1, 2, 4, 5)] + [(3, 9, 50, 50, 10, 10)]
    metrics = evaluate([(f, 1, *BOX) for f in range(1, 6)], results, 5)
    assert (metrics["Frag"], metrics["IDSW"]) == (1, 1)
    (event,) = metrics.fragmentations
    assert (event.frame, event.gt_id, event.tracker_id, event.prev_tracker_id, event.prev_match_frame) == (
        4,
        1,
        8,
        7,
        2,
    )
