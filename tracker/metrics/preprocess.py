"""MOTChallenge preprocessing, as TrackEval's MotChallenge2DBox does it, into per-frame evaluation data.

Per frame (rows kept in file order, because Hungarian ties depend on it):
1. similarity: the IoU of every gt box (all classes, zero-marked too) with every tracker box;
2. MOT16/17/20 and DanceTrack: tracker boxes matched (Hungarian on IoU, pairs below 0.5 - eps zeroed) to
   a gt box of a distractor class are removed: they are neither TP nor FP. MOT15 skips this step;
3. gt rows whose consider flag truncates to 0 are removed, and outside MOT15 every gt row whose class is
   not pedestrian (1). Visibility is not used: TrackEval keeps low-visibility pedestrians.
Ids are then relabelled to contiguous indices. DanceTrack goes through the MOT17 rules, as it does in
TrackEval (DanceTrack's gt has only class-1, flag-1 rows, so nothing is removed there).

Bad input that TrackEval rejects raises InputError naming the file and line: frames beyond the
sequence length, an id twice in one frame, tracker column 8 (class) above 1, and outside MOT15 gt classes
outside 1..13. check_ground_truth() makes the ground truth's share of these checks on its own, so that a
run can refuse bad ground truth before it tracks rather than after.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from tracker.errors import InputError
from tracker.hungarian import linear_sum_assignment
from tracker.io.mot import GroundTruth, SequenceInfo, TrackResults
from tracker.metrics.similarity import EPS, box_iou


class Benchmark(StrEnum):
    """The MOTChallenge-style benchmarks whose preprocessing rules TrackEval implements."""

    MOT15 = "MOT15"
    MOT16 = "MOT16"
    MOT17 = "MOT17"
    MOT20 = "MOT20"
    DANCETRACK = "DanceTrack"


PEDESTRIAN = 1
VALID_GT_CLASSES = np.arange(1, 14)
"""pedestrian, person_on_vehicle, car, bicycle, motorbike, non_mot_vehicle, static_person, distractor,
occluder, occluder_on_ground, occluder_full, reflection, crowd."""
DISTRACTOR_CLASSES = np.array([2, 7, 8, 12])
"""person_on_vehicle, static_person, distractor, reflection."""
MOT20_DISTRACTOR_CLASSES = np.array([2, 6, 7, 8, 12])
"""MOT20 also counts non_mot_vehicle (6) as a distractor."""
DISTRACTOR_IOU = 0.5

_NAME_PREFIXES = (
    ("mot16-", Benchmark.MOT16),
    ("mot17-", Benchmark.MOT17),
    ("mot20-", Benchmark.MOT20),
    ("dancetrack", Benchmark.DANCETRACK),
)


@dataclass(frozen=True)
class EvalData:
    """One sequence after preprocessing, frame by frame for frames 1..len(frames).

    Per frame t: `gt_ids[t]` and `tracker_ids[t]` are contiguous id indices (0..G-1, 0..T-1) in file row
    order, `similarity[t]` their (g, t) IoU. `gt_id_values[i]` is the file id of gt index i, likewise
    `tracker_id_values`.
    """

    frames: np.ndarray
    gt_ids: list[np.ndarray]
    tracker_ids: list[np.ndarray]
    similarity: list[np.ndarray]
    gt_id_values: np.ndarray
    tracker_id_values: np.ndarray

    @property
    def num_gt_ids(self) -> int:
        return len(self.gt_id_values)

    @property
    def num_tracker_ids(self) -> int:
        return len(self.tracker_id_values)

    @property
    def gt_id_counts(self) -> np.ndarray:
        """(G,) number of frames each gt id appears in."""
        return _count_ids(self.gt_ids, self.num_gt_ids)

    @property
    def tracker_id_counts(self) -> np.ndarray:
        """(T,) number of frames each tracker id appears in."""
        return _count_ids(self.tracker_ids, self.num_tracker_ids)

    @property
    def num_gt_dets(self) -> int:
        return sum(len(ids) for ids in self.gt_ids)

    @property
    def num_tracker_dets(self) -> int:
        return sum(len(ids) for ids in self.tracker_ids)


def _count_ids(ids_by_frame: list[np.ndarray], num_ids: int) -> np.ndarray:
    return np.bincount(np.concatenate([np.empty(0, np.int64), *ids_by_frame]), minlength=num_ids)


def infer_benchmark(sequence_name: str, gt: GroundTruth) -> Benchmark:
    """MOT16/MOT17/MOT20/DanceTrack from the name's prefix; MOT15 for MOT15's 10-column gt files (world
    coordinates, not classes, in columns 8-10) or gt without a class column (all -1); else MOT17."""
    lowered = sequence_name.lower()
    for prefix, benchmark in _NAME_PREFIXES:
        if lowered.startswith(prefix):
            return benchmark
    if gt.columns >= 10 or np.all(gt.classes == -1):
        return Benchmark.MOT15
    return Benchmark.MOT17


def parse_benchmark(value: Benchmark | str) -> Benchmark:
    """The Benchmark for a name such as "MOT17"; InputError listing the valid names otherwise."""
    try:
        return Benchmark(value)
    except ValueError:
        names = ", ".join(b.value for b in Benchmark)
        raise InputError(f"unknown benchmark {value!r}; expected one of {names}") from None


def check_ground_truth(gt: GroundTruth, info: SequenceInfo, benchmark: Benchmark | str | None = None) -> None:
    """InputError naming file and line for ground truth that evaluating it would refuse: a frame beyond
    seqLength, an id twice in one frame, a class outside 1..13 (benchmarks with classes; None infers)."""
    chosen = infer_benchmark(info.name, gt) if benchmark is None else parse_benchmark(benchmark)
    _check_frames(gt, info.length)
    _check_unique_ids(gt, "gt id")
    if chosen is not Benchmark.MOT15:
        _check_gt_classes(gt, np.trunc(gt.classes))


def preprocess(
    gt: GroundTruth, results: TrackResults, benchmark: Benchmark | str, length: int | None = None
) -> EvalData:
    """Apply `benchmark`'s preprocessing; `length` is seqLength (default: the last frame with a row)."""
    benchmark = parse_benchmark(benchmark)
    if length is None:
        length = int(max(gt.frames.max(initial=0), results.frames.max(initial=0)))
    for table, what in ((gt, "gt id"), (results, "track id")):
        _check_frames(table, length)
        _check_unique_ids(table, what)
    _check_tracker_classes(results)

    # TrackEval reads the consider flag and the class as integers, truncating.
    gt_classes = np.trunc(gt.classes)
    keep_gt = np.trunc(gt.consider) != 0
    removes_distractors = benchmark is not Benchmark.MOT15
    if removes_distractors:
        _check_gt_classes(gt, gt_classes)
        keep_gt &= gt_classes == PEDESTRIAN
    distractors = MOT20_DISTRACTOR_CLASSES if benchmark is Benchmark.MOT20 else DISTRACTOR_CLASSES
    is_distractor = np.isin(gt_classes, distractors)

    gt_rows_by_frame = _rows_by_frame(gt.frames, length)
    tracker_rows_by_frame = _rows_by_frame(results.frames, length)
    kept_gt_rows, kept_tracker_rows, similarity = [], [], []
    for gt_rows, tracker_rows in zip(gt_rows_by_frame, tracker_rows_by_frame, strict=True):
        iou = box_iou(gt.boxes[gt_rows], results.boxes[tracker_rows])
        if removes_distractors and len(gt_rows) and len(tracker_rows):
            keep_tracker = ~_matched_to_distractor(iou, is_distractor[gt_rows])
            tracker_rows, iou = tracker_rows[keep_tracker], iou[:, keep_tracker]
        keep = keep_gt[gt_rows]
        kept_gt_rows.append(gt_rows[keep])
        kept_tracker_rows.append(tracker_rows)
        similarity.append(iou[keep])

    gt_id_values, gt_ids = _relabel(gt.ids, kept_gt_rows)
    tracker_id_values, tracker_ids = _relabel(results.ids, kept_tracker_rows)
    return EvalData(
        frames=np.arange(1, length + 1),
        gt_ids=gt_ids,
        tracker_ids=tracker_ids,
        similarity=similarity,
        gt_id_values=gt_id_values,
        tracker_id_values=tracker_id_values,
    )


def _matched_to_distractor(iou: np.ndarray, gt_is_distractor: np.ndarray) -> np.ndarray:
    """(T,) mask of tracker boxes that the IoU >= 0.5 Hungarian matching pairs with a distractor gt box."""
    scores = np.where(iou < DISTRACTOR_IOU - EPS, 0.0, iou)
    rows, cols = linear_sum_assignment(-scores)
    matched = scores[rows, cols] > EPS
    removed = np.zeros(iou.shape[1], dtype=bool)
    removed[cols[matched & gt_is_distractor[rows]]] = True
    return removed


def _rows_by_frame(frames: np.ndarray, length: int) -> list[np.ndarray]:
    """Row indices of each frame 1..length, in file order (a stable sort keeps it)."""
    order = np.argsort(frames, kind="stable")
    bounds = np.searchsorted(frames[order], np.arange(1, length + 2))
    return [order[start:stop] for start, stop in itertools.pairwise(bounds)]


def _relabel(ids: np.ndarray, rows_by_frame: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The sorted distinct ids of the kept rows, and each frame's ids as indices into them."""
    values = np.unique(ids[np.concatenate([np.empty(0, np.int64), *rows_by_frame])])
    return values, [np.searchsorted(values, ids[rows]) for rows in rows_by_frame]


def _where(table: GroundTruth | TrackResults, row: int) -> str:
    """`path:line` of a row, for error messages (the row number where the table was built in memory)."""
    line = int(table.lines[row]) if table.lines is not None else row + 1
    return f"{table.source or '<results>'}:{line}"


def _check_frames(table: GroundTruth | TrackResults, length: int) -> None:
    beyond = np.flatnonzero(table.frames > length)
    if beyond.size:
        row = int(beyond[0])
        raise InputError(
            f"{_where(table, row)}: frame {int(table.frames[row])} is beyond the sequence length {length}"
        )


def _check_unique_ids(table: GroundTruth | TrackResults, what: str) -> None:
    frames, ids = table.frames, table.ids
    order = np.lexsort((ids, frames))
    repeated = (frames[order][1:] == frames[order][:-1]) & (ids[order][1:] == ids[order][:-1])
    if repeated.any():
        # lexsort is stable, so order[k + 1] is the later of the two rows in the file.
        row = int(order[np.flatnonzero(repeated)[0] + 1])
        raise InputError(
            f"{_where(table, row)}: {what} {int(ids[row])} appears twice in frame {int(frames[row])}"
        )


def _check_tracker_classes(results: TrackResults) -> None:
    if results.classes is None:
        return
    invalid = np.flatnonzero(np.trunc(results.classes) > PEDESTRIAN)
    if invalid.size:
        row = int(invalid[0])
        raise InputError(
            f"{_where(results, row)}: column 8 is {results.classes[row]:g}; TrackEval reads it as the "
            "class and evaluates only pedestrians (1, or -1 when unused)"
        )


def _check_gt_classes(gt: GroundTruth, gt_classes: np.ndarray) -> None:
    invalid = np.flatnonzero(~np.isin(gt_classes, VALID_GT_CLASSES))
    if invalid.size:
        row = int(invalid[0])
        raise InputError(
            f"{_where(gt, row)}: class {gt.classes[row]:g} is not a MOTChallenge class (1..13); "
            "gt without classes (-1, as in MOT15) needs the MOT15 benchmark"
        )
