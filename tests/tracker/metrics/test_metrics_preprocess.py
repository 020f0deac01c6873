"""MOTChallenge preprocessing (TrackEval's MotChallenge2DBox), box IoU, benchmark inference, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.metrics_cases import evaluate, make_gt, make_results
from tracker.errors import InputError
from tracker.metrics import Benchmark, infer_benchmark
from tracker.metrics.preprocess import preprocess
from tracker.metrics.similarity import box_iou


def place(slot: int, height: float = 10) -> tuple[float, float, float, float]:
    return (100 * slot, 0, 10, height)


# One frame. gt rows (frame, id, box, consider, class, visibility) and a tracker box exactly on each, except
# on the static person (slot 1) where it covers half the box: IoU exactly 0.5, still a distractor match.
GT_ROWS = [
    (1, 1, *place(0), 1, 1, 1.0),  # pedestrian
    (1, 2, *place(1), 0, 7, 1.0),  # static_person: distractor
    (1, 3, *place(2), 0, 1, 1.0),  # zero-marked pedestrian: not a distractor
    (1, 4, *place(3), 0, 3, 1.0),  # car: not a distractor
    (1, 5, *place(4), 1, 1, 0.0),  # pedestrian with visibility 0: TrackEval keeps it
    (1, 6, *place(5), 1, 12, 1.0),  # reflection: distractor
    (1, 7, *place(6), 1, 6, 1.0),  # non_mot_vehicle: distractor in MOT20 only
]
RESULT_ROWS = [(1, 10 + slot, *place(slot, 5 if slot == 1 else 10)) for slot in range(7)]
RESULT_ROWS.append((1, 99, *place(9)))  # far from everything: an FP everywhere


@pytest.mark.parametrize(
    ("benchmark", "dets", "gt_dets", "tp", "fp"),
    [
        # kept gt: the two consider-1 pedestrians; tracker boxes on classes 7 and 12 removed; the boxes on the
        # zero-marked pedestrian, the car, class 6 and the far one are FPs.
        ("MOT17", 6, 2, 2, 4),
        ("MOT16", 6, 2, 2, 4),
        ("DanceTrack", 6, 2, 2, 4),
        # MOT20 also removes the box on class 6.
        ("MOT20", 5, 2, 2, 3),
        # MOT15: no distractor step and no class filter: gt rows with consider != 0 are kept (ids 1, 5, 6, 7).
        ("MOT15", 8, 4, 4, 4),
    ],
)
def test_distractor_and_zero_marked_rules(benchmark: str, dets: int, gt_dets: int, tp: int, fp: int) -> None:
    m = evaluate(GT_ROWS, RESULT_ROWS, length=1, benchmark=benchmark)
    assert (m["Dets"], m["GT_Dets"], m["CLR_TP"], m["CLR_FP"], m["CLR_FN"]) == (dets, gt_dets, tp, fp, 0)


def test_box_nearer_a_distractor_than_a_pedestrian_is_removed() -> None:
    # The tracker box (0, 0, 10, 7) has IoU 0.7 with the pedestrian (0, 0, 10, 10) and 1.0 with a distractor
    # (class 2) on the same spot: the Hungarian matching pairs it with the distractor, so it is removed and
    # the pedestrian is a miss.
    gt = [(1, 1, 0, 0, 10, 10, 1, 1, 1.0), (1, 2, 0, 0, 10, 7, 0, 2, 1.0)]
    m = evaluate(gt, [(1, 5, 0, 0, 10, 7)], length=1, benchmark="MOT17")
    assert (m["Dets"], m["CLR_TP"], m["CLR_FN"], m["CLR_FP"]) == (0, 0, 1, 0)


def test_box_below_half_iou_with_a_distractor_stays() -> None:
    gt = [(1, 2, 0, 0, 10, 10, 0, 7, 1.0)]
    m = evaluate(gt, [(1, 5, 0, 0, 10, 4.9)], length=1, benchmark="MOT17")
    assert (m["Dets"], m["CLR_FP"]) == (1, 1)


def test_consider_flag_is_truncated_like_trackeval() -> None:
    # TrackEval casts the flag to int: 0.5 -> 0 removes the row, -1 (MOT15 "unused") keeps it.
    gt = [(1, 1, *place(0), 0.5, 1, 1.0), (1, 2, *place(1), -1, 1, 1.0)]
    m = evaluate(gt, [], length=1, benchmark="MOT17")
    assert (m["GT_Dets"], m["GT_IDs"]) == (1, 1)


def test_ids_relabelled_but_events_keep_file_ids() -> None:
    data = preprocess(
        make_gt([(1, 40, *place(0)), (2, 7, *place(0))]),
        make_results([(1, 900, *place(0)), (2, 3, *place(0))]),
        "MOT15",
    )
    assert data.gt_id_values.tolist() == [7, 40]
    assert [ids.tolist() for ids in data.gt_ids] == [[1], [0]]
    assert data.tracker_id_values.tolist() == [3, 900]
    assert len(data.frames) == 2


def test_box_iou_conventions() -> None:
    gt = np.array([[0, 0, 10, 10]], dtype=float)
    tracker = np.array(
        [
            [0, 0, 10, 10],  # same: 1
            [0, 0, 10, 5],  # half: 0.5
            [5, 0, 10, 10],  # half overlap: 50 / 150
            [10, 0, 10, 10],  # touching: 0
            [0, 0, 0, 10],  # zero width: 0
            [0, 0, -5, 10],  # negative width: 0
        ],
        dtype=float,
    )
    np.testing.assert_array_equal(box_iou(gt, tracker), [[1.0, 0.5, 50 / 150, 0.0, 0.0, 0.0]])
    assert box_iou(np.empty((0, 4)), tracker).shape == (0, 6)
    assert box_iou(gt, np.empty((0, 4))).shape == (1, 0)


def test_infer_benchmark() -> None:
    with_classes = make_gt([(1, 1, *place(0), 1, 1, 1.0)])
    without_classes = make_gt([(1, 1, *place(0), 1, -1, -1)])
    assert infer_benchmark("MOT17-02-FRCNN", with_classes) is Benchmark.MOT17
    assert infer_benchmark("MOT16-05", with_classes) is Benchmark.MOT16
    assert infer_benchmark("MOT20-01", with_classes) is Benchmark.MOT20
    assert infer_benchmark("dancetrack0004", with_classes) is Benchmark.DANCETRACK
    assert infer_benchmark("TUD-Campus", without_classes) is Benchmark.MOT15
    assert infer_benchmark("my-video", with_classes) is Benchmark.MOT17


@pytest.mark.parametrize(
    ("gt_rows", "result_rows", "benchmark", "message"),
    [
        (
            [(1, 1, *place(0))],
            [(3, 1, *place(0))],
            "MOT15",
            "results.txt:1: frame 3 is beyond the sequence length 2",
        ),
        ([(5, 1, *place(0))], [], "MOT15", "gt.txt:1: frame 5 is beyond"),
        (
            [],
            [(1, 4, *place(0)), (2, 4, *place(0)), (1, 4, *place(1))],
            "MOT15",
            "results.txt:3: track id 4 appears twice in frame 1",
        ),
        ([(1, 2, *place(0)), (1, 2, *place(1))], [], "MOT15", "gt.txt:2: gt id 2 appears twice in frame 1"),
        ([], [(1, 4, *place(0), 2)], "MOT15", "results.txt:1: column 8 is 2"),
        ([(1, 1, *place(0), 1, -1, -1)], [], "MOT17", "gt.txt:1: class -1 is not a MOTChallenge class"),
        ([(1, 1, *place(0), 1, 14, 1)], [], "MOT20", "gt.txt:1: class 14 is not a MOTChallenge class"),
        ([], [], "MOT18", "unknown benchmark 'MOT18'"),
    ],
)
def test_bad_input_names_file_and_line(
    gt_rows: list, result_rows: list, benchmark: str, message: str
) -> None:
    with pytest.raises(InputError) as raised:
        evaluate(gt_rows, result_rows, length=2, benchmark=benchmark)
    assert message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_tracker_class_one_or_unused_is_accepted() -> None:
    m = evaluate([(1, 1, *place(0))], [(1, 4, *place(0), 1), (1, 5, *place(1), 1.9)], length=1)
    assert m["Dets"] == 2  # 1.9 truncates to 1, as TrackEval's int cast does
