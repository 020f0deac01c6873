"""CLEAR metrics and ID-switch events on hand-computed cases (TrackEval's semantics, derivations inline).

Boxes: the gt box is (0, 0, 10, 10), area 100; a tracker box (0, 0, 10, h) inside it has IoU h / 10.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.metrics_cases import evaluate, make_gt, make_results
from tracker.metrics import IdSwitchEvent, id_switch_events
from tracker.metrics.clear import clear
from tracker.metrics.identity import identity
from tracker.metrics.preprocess import EvalData

GT_BOX = (0, 0, 10, 10)


def box(height: float, x: float = 0) -> tuple[float, float, float, float]:
    return (x, 0, 10, height)


def test_perfect_tracking() -> None:
    m = evaluate([(f, 1, *GT_BOX) for f in (1, 2, 3)], [(f, 7, *GT_BOX) for f in (1, 2, 3)], length=3)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["IDSW"], m["Frag"]) == (3, 0, 0, 0, 0)
    assert (m["MOTA"], m["MOTP"], m["MODA"], m["MOTAL"], m["sMOTA"]) == (1.0, 1.0, 1.0, 1.0, 1.0)
    assert (m["MT"], m["PT"], m["ML"], m["MTR"], m["CLR_Frames"]) == (1, 0, 0, 1.0, 3)


def test_empty_tracker_is_trackeval_early_return() -> None:
    # Two gt ids, 3 boxes, nothing tracked: FN 3, ML 2, MLR 1; TrackEval skips its derived fields here, so
    # CLR_Frames stays 0 and every ratio 0.
    m = evaluate([(1, 1, *GT_BOX), (2, 1, *GT_BOX), (2, 2, 50, 0, 10, 10)], [], length=4)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["ML"], m["MLR"]) == (0, 3, 0, 2, 1.0)
    assert (m["MOTA"], m["MOTP"], m["CLR_Frames"], m["FP_per_frame"]) == (0.0, 0.0, 0, 0.0)
    assert isinstance(m["CLR_FN"], int)
    assert isinstance(m["MOTA"], float)


def test_empty_gt_reports_mota_zero_not_minus_fp() -> None:
    # 2 tracker boxes, no gt: FP 2; MOTA would be (0 - 2) / max(1, 0) = -2, but TrackEval returns 0.
    m = evaluate([], [(1, 5, *GT_BOX), (2, 5, *GT_BOX)], length=2)
    assert (m["CLR_FP"], m["CLR_FN"], m["MOTA"], m["MLR"], m["CLR_Frames"]) == (2, 0, 0.0, 1.0, 0)


def test_both_empty() -> None:
    m = evaluate([], [], length=3)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["MOTA"], m["MLR"], m["ML"]) == (0, 0, 0, 0.0, 1.0, 0)


def test_frame_without_boxes_counts_in_frames_only() -> None:
    # Frames 1 and 3 tracked by id 10, frame 2 has no boxes at all, frame 3 also an FP (id 11, far away).
    # Frame 2 is skipped entirely, so it neither fragments nor switches; it still counts in CLR_Frames:
    # FP_per_frame = 1 / 3.
    gt = [(1, 1, *GT_BOX), (3, 1, *GT_BOX)]
    results = [(1, 10, *GT_BOX), (3, 10, *GT_BOX), (3, 11, 100, 100, 10, 10)]
    m = evaluate(gt, results, length=3)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["IDSW"], m["Frag"], m["CLR_Frames"]) == (
        2,
        0,
        1,
        0,
        0,
        3,
    )
    assert m["FP_per_frame"] == pytest.approx(1 / 3, abs=1e-15)
    assert m["MOTA"] == pytest.approx((2 - 1) / 2, abs=1e-15)


def test_iou_exactly_half_matches_and_just_below_does_not() -> None:
    # IoU 50 / 100 = 0.5 is a match (TrackEval: IoU >= 0.5 - eps); 49 / 100 is not.
    at = evaluate([(1, 1, *GT_BOX)], [(1, 10, *box(5))], length=1)
    assert (at["CLR_TP"], at["CLR_FN"], at["CLR_FP"], at["MOTP"]) == (1, 0, 0, 0.5)
    below = evaluate([(1, 1, *GT_BOX)], [(1, 10, *box(4.9))], length=1)
    assert (below["CLR_TP"], below["CLR_FN"], below["CLR_FP"]) == (0, 1, 1)


def test_eps_below_half_matches_in_clear_but_not_in_identity() -> None:
    # TrackEval's CLEAR tests IoU >= 0.5 - eps, its Identity IoU >= 0.5 exactly: an IoU one ulp below 0.5
    # is a CLEAR TP and an Identity miss.
    just_below = np.nextafter(0.5, 0.0)
    data = _one_pair_data(just_below)
    assert clear(data).fields["CLR_TP"] == 1
    assert identity(data)["IDTP"] == 0


def _one_pair_data(iou: float) -> EvalData:
    return EvalData(
        frames=np.array([1]),
        gt_ids=[np.array([0])],
        tracker_ids=[np.array([0])],
        similarity=[np.array([[iou]])],
        gt_id_values=np.array([1]),
        tracker_id_values=np.array([10]),
    )


def test_id_switch_after_a_gap_is_counted_against_the_last_match() -> None:
    # gt 1 in frames 1, 2, 5 (absent 3-4); tracker 10 on it in 1-2, tracker 20 in 5. gt 2 (far away) is
    # tracked by 30 in every frame, so frames 3-4 are evaluated. In frame 5 gt 1 was last matched to 10, in
    # frame 2: one switch (5, 1, 10, 20, 2). Frag: gt 1 starts a track in 1 and again in 5 -> 1.
    # TP 3 + 5 = 8, MOTA = (8 - 0 - 1) / 8; MOTAL = (8 - 0 - log10(1)) / 8 = 1.
    far = (50, 50, 10, 10)
    gt = [(f, 1, *GT_BOX) for f in (1, 2, 5)] + [(f, 2, *far) for f in range(1, 6)]
    results = [(1, 10, *GT_BOX), (2, 10, *GT_BOX), (5, 20, *GT_BOX)] + [(f, 30, *far) for f in range(1, 6)]
    m = evaluate(gt, results, length=5)
    assert (m["CLR_TP"], m["IDSW"], m["Frag"], m["MT"]) == (8, 1, 1, 2)
    assert m["MOTA"] == 7 / 8
    assert m["MOTAL"] == 1.0
    assert m.id_switches == (IdSwitchEvent(5, 1, 10, 20, 2),)


def test_frame_without_tracker_boxes_keeps_the_continuation_bonus() -> None:
    # gt 1 in frames 1-4; tracker 10 matches it in 1-2 (IoU 0.9), frame 3 has no tracker box, frame 4 has
    # 10 at IoU 0.6 and 20 at IoU 0.9. Frame 3 is skipped, so frame 2's match still earns the 1000 bonus:
    # 10 is kept (no switch, no new fragment) and 20 is an FP. Had frame 3 reset it, 20 would win.
    # TP 3, FN 1, FP 1, MOTP = (0.9 + 0.9 + 0.6) / 3; tracked 3/4 = 0.75 -> PT.
    gt = [(f, 1, *GT_BOX) for f in range(1, 5)]
    results = [(1, 10, *box(9)), (2, 10, *box(9)), (4, 10, *box(6)), (4, 20, *box(9))]
    m = evaluate(gt, results, length=4)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["IDSW"], m["Frag"]) == (3, 1, 1, 0, 0)
    assert m["MOTP"] == pytest.approx(0.8, abs=1e-15)
    assert (m["MT"], m["PT"], m["ML"]) == (0, 1, 0)


def test_continuation_bonus_breaks_an_iou_tie() -> None:
    # Frame 2 has two identical boxes on the gt: the previous match (10) is kept, not the other id.
    gt = [(1, 1, *GT_BOX), (2, 1, *GT_BOX)]
    for first, second in ((10, 20), (20, 10)):
        results = [(1, 10, *GT_BOX), (2, first, *GT_BOX), (2, second, *GT_BOX)]
        m = evaluate(gt, results, length=2)
        assert (m["IDSW"], m["CLR_TP"], m["CLR_FP"]) == (0, 2, 1)


def test_fragmentation_needs_evaluated_frames() -> None:
    # gt 1 in frames 1-6, tracker 10 on it in frames 1, 2, 4, 6. With a far FP box (99) in every frame,
    # frames 3 and 5 are evaluated and interrupt the track: 3 starts -> Frag 2. Without it those frames
    # have no tracker box, are skipped, and the track never looks interrupted: Frag 0.
    gt = [(f, 1, *GT_BOX) for f in range(1, 7)]
    track = [(f, 10, *GT_BOX) for f in (1, 2, 4, 6)]
    clutter = [(f, 99, 200, 200, 10, 10) for f in range(1, 7)]
    fragmented = evaluate(gt, track + clutter, length=6)
    assert (fragmented["Frag"], fragmented["IDSW"], fragmented["CLR_TP"], fragmented["CLR_FP"]) == (
        2,
        0,
        4,
        6,
    )
    assert evaluate(gt, track, length=6)["Frag"] == 0


def test_mostly_tracked_boundaries() -> None:
    # Five gt ids over 10 frames, tracked in their first 9, 8, 2, 1, 0 frames. MT needs > 0.8 (9/10 only;
    # 8/10 is PT), PT needs >= 0.2 (2/10 is PT), the rest ML: MT 1, PT 2, ML 2.
    tracked_frames = (9, 8, 2, 1, 0)
    gt, results = [], []
    for index, k in enumerate(tracked_frames):
        place = (30 * index, 0, 10, 10)
        gt += [(f, index + 1, *place) for f in range(1, 11)]
        results += [(f, index + 1, *place) for f in range(1, k + 1)]
    m = evaluate(gt, results, length=10)
    assert (m["MT"], m["PT"], m["ML"]) == (1, 2, 2)
    assert (m["MTR"], m["PTR"], m["MLR"]) == (0.2, 0.4, 0.4)
    assert m["Frag"] == 0


def test_id_switch_events_api_without_info_or_benchmark() -> None:
    gt = make_gt([(1, 1, *GT_BOX), (2, 1, *GT_BOX), (9, 1, *GT_BOX)])
    results = make_results([(1, 4, *GT_BOX), (2, 4, *GT_BOX), (9, 6, *GT_BOX)])
    assert id_switch_events(gt, results) == [IdSwitchEvent(9, 1, 4, 6, 2)]
    assert id_switch_events(gt, results, "MOT15") == [IdSwitchEvent(9, 1, 4, 6, 2)]


def test_swapped_identities_give_one_event_each_in_gt_row_order() -> None:
    # Two gt ids swap trackers in frame 2: two switches in the same frame, listed in gt row order.
    a, b = (0, 0, 10, 10), (50, 0, 10, 10)
    gt = [(1, 1, *a), (1, 2, *b), (2, 1, *a), (2, 2, *b)]
    results = [(1, 7, *a), (1, 8, *b), (2, 8, *a), (2, 7, *b)]
    m = evaluate(gt, results, length=2)
    assert m.id_switches == (IdSwitchEvent(2, 1, 7, 8, 1), IdSwitchEvent(2, 2, 8, 7, 1))
    assert m["IDSW"] == 2
