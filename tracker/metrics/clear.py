"""CLEAR MOT metrics (Bernardin & Stiefelhagen 2008) as TrackEval computes them, with the ID switches.

Each frame is matched by Hungarian assignment on IoU (pairs below 0.5 - eps cannot match) plus a bonus
of 1000 for a pair that continues the previous frame's match, so that a track is kept before IoU is
maximised. "Previous frame" means the last frame that had both gt and tracker boxes: frames without
either are skipped and leave that memory alone. An ID switch is a gt id matched to a tracker id other
than the one it was last matched to, at any earlier frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tracker.hungarian import linear_sum_assignment
from tracker.metrics.preprocess import EvalData
from tracker.metrics.similarity import EPS

THRESHOLD = 0.5
CONTINUATION_BONUS = 1000.0
SUMMED_FIELDS = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag", "CLR_Frames", "MOTP_sum")
"""The counts that CLEAR adds up over sequences; every other field is derived from them."""
MOSTLY_TRACKED = 0.8
"""A gt id matched in more than this fraction of its frames is mostly tracked (MT)."""
MOSTLY_LOST = 0.2
"""A gt id matched in fewer than this fraction of its frames is mostly lost (ML); in between, PT."""


@dataclass(frozen=True)
class IdSwitchEvent:
    """One ID switch as CLEAR counts it; ids are the ones in the gt and results files."""

    frame: int
    gt_id: int
    prev_tracker_id: int
    new_tracker_id: int
    prev_match_frame: int
    """The frame where gt_id was last matched, to prev_tracker_id."""


@dataclass(frozen=True)
class FragmentEvent:
    """One fragmentation as CLEAR counts it (Frag): gt_id tracked again after frames untracked."""

    frame: int
    """The frame where gt_id is tracked again."""
    gt_id: int
    tracker_id: int
    """The track that has it now."""
    prev_tracker_id: int
    """The track that had it before the gap (the same one when no ID switch came with the gap)."""
    prev_match_frame: int
    """The last frame it was tracked before the gap."""


NO_MATCHES = np.empty((0, 3), np.int64)
NO_OBJECTS = np.empty((0, 2), np.int64)


@dataclass(frozen=True)
class ClearResult:
    fields: dict[str, float]
    id_switches: list[IdSwitchEvent]
    fragmentations: list[FragmentEvent] = field(default_factory=list)
    matches: np.ndarray = field(default_factory=lambda: NO_MATCHES)
    """(K, 3) int64 frame, gt id, tracker id of every match CLEAR made, in frame order: which track
    covered each object at each frame (the report's identity timelines)."""
    present: np.ndarray = field(default_factory=lambda: NO_OBJECTS)
    """(G, 2) int64 frame, gt id of every ground-truth box evaluated, in frame order: where each object
    was there to be covered (a timeline's frames that no match covers are misses)."""


def clear(data: EvalData) -> ClearResult:
    """CLEAR fields (TrackEval's names) and ID-switch events of one preprocessed sequence."""
    present = _present(data)
    if data.num_tracker_dets == 0 or data.num_gt_dets == 0:
        return ClearResult(_without_matches(data), [], present=present)

    num_gt_ids = data.num_gt_ids
    last_tracker = np.full(num_gt_ids, -1)  # tracker index each gt id was last matched to (-1: never)
    last_match_frame = np.zeros(num_gt_ids, dtype=np.int64)
    previous_step_tracker = np.full(num_gt_ids, -1)  # its match in the previous evaluated frame
    frames_present = np.zeros(num_gt_ids)
    frames_matched = np.zeros(num_gt_ids)
    track_starts = np.zeros(num_gt_ids)  # times a gt id went from untracked to tracked, for Frag
    tp = fn = fp = 0
    motp_sum = 0.0
    switches: list[IdSwitchEvent] = []
    fragmentations: list[FragmentEvent] = []
    matches: list[np.ndarray] = []

    for frame, gt_ids, tracker_ids, similarity in zip(
        data.frames, data.gt_ids, data.tracker_ids, data.similarity, strict=True
    ):
        if len(gt_ids) == 0:
            fp += len(tracker_ids)
            continue
        if len(tracker_ids) == 0:
            fn += len(gt_ids)
            frames_present[gt_ids] += 1
            continue

        continues = tracker_ids[None, :] == previous_step_tracker[gt_ids][:, None]
        score = CONTINUATION_BONUS * continues + similarity
        score[similarity < THRESHOLD - EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        matched = score[rows, cols] > EPS
        rows, cols = rows[matched], cols[matched]
        matched_gt, matched_tracker = gt_ids[rows], tracker_ids[cols]
        matches.append(
            np.stack(
                [
                    np.full(rows.size, int(frame), np.int64),
                    data.gt_id_values[matched_gt].astype(np.int64),
                    data.tracker_id_values[matched_tracker].astype(np.int64),
                ],
                axis=1,
            )
        )

        before = last_tracker[matched_gt]
        switched = (before >= 0) & (before != matched_tracker)
        switches.extend(
            IdSwitchEvent(
                frame=int(frame),
                gt_id=int(data.gt_id_values[gt]),
                prev_tracker_id=int(data.tracker_id_values[old]),
                new_tracker_id=int(data.tracker_id_values[new]),
                prev_match_frame=int(last_match_frame[gt]),
            )
            for gt, old, new in zip(
                matched_gt[switched], before[switched], matched_tracker[switched], strict=True
            )
        )

        frames_present[gt_ids] += 1
        frames_matched[matched_gt] += 1
        # A start after the first is a fragmentation (Frag counts every start but each object's first).
        resumed = (previous_step_tracker[matched_gt] < 0) & (track_starts[matched_gt] > 0)
        fragmentations.extend(
            FragmentEvent(
                frame=int(frame),
                gt_id=int(data.gt_id_values[gt]),
                tracker_id=int(data.tracker_id_values[new]),
                prev_tracker_id=int(data.tracker_id_values[old]),
                prev_match_frame=int(last_match_frame[gt]),
            )
            for gt, old, new in zip(
                matched_gt[resumed], last_tracker[matched_gt][resumed], matched_tracker[resumed], strict=True
            )
        )
        was_untracked = previous_step_tracker < 0
        last_tracker[matched_gt] = matched_tracker
        last_match_frame[matched_gt] = frame
        previous_step_tracker[:] = -1
        previous_step_tracker[matched_gt] = matched_tracker
        track_starts += was_untracked & (previous_step_tracker >= 0)

        tp += len(rows)
        fn += len(gt_ids) - len(rows)
        fp += len(tracker_ids) - len(rows)
        motp_sum += float(similarity[rows, cols].sum())

    tracked_ratio = frames_matched[frames_present > 0] / frames_present[frames_present > 0]
    mostly_tracked = int(np.sum(tracked_ratio > MOSTLY_TRACKED))
    partly_tracked = int(np.sum(tracked_ratio >= MOSTLY_LOST)) - mostly_tracked
    counts = {
        "CLR_TP": tp,
        "CLR_FN": fn,
        "CLR_FP": fp,
        "IDSW": len(switches),
        "MT": mostly_tracked,
        "PT": partly_tracked,
        "ML": num_gt_ids - mostly_tracked - partly_tracked,
        "Frag": int(np.sum(track_starts[track_starts > 0] - 1)),
        "CLR_Frames": len(data.frames),
        "MOTP_sum": motp_sum,
    }
    covered = np.concatenate(matches) if matches else NO_MATCHES
    return ClearResult(clear_from_counts(counts), switches, fragmentations, covered, present)


def _present(data: EvalData) -> np.ndarray:
    """Frame and gt id of every evaluated ground-truth box."""
    if data.num_gt_dets == 0:
        return NO_OBJECTS
    frames = np.concatenate(
        [np.full(len(ids), int(f), np.int64) for f, ids in zip(data.frames, data.gt_ids, strict=True)]
    )
    ids = data.gt_id_values[np.concatenate(data.gt_ids).astype(np.int64)].astype(np.int64)
    return np.stack([frames, ids], axis=1)


def _without_matches(data: EvalData) -> dict[str, float]:
    """TrackEval's early return for an empty tracker or empty gt: the counts, MLR = 1 and every other
    field 0 (it skips its derived fields here, so MOTA is 0, not -FP, and CLR_Frames is 0)."""
    fields = clear_from_counts(dict.fromkeys(SUMMED_FIELDS, 0))
    fields.update(CLR_FN=data.num_gt_dets, CLR_FP=data.num_tracker_dets, ML=data.num_gt_ids, MLR=1.0)
    return fields


def clear_from_counts(counts: dict[str, float]) -> dict[str, float]:
    """Every CLEAR field from SUMMED_FIELDS; shared by one sequence and a combination of sequences."""
    tp, fn, fp, idsw = counts["CLR_TP"], counts["CLR_FN"], counts["CLR_FP"], counts["IDSW"]
    motp_sum = counts["MOTP_sum"]
    num_gt_ids = max(1.0, counts["MT"] + counts["PT"] + counts["ML"])
    gt_dets = max(1.0, tp + fn)
    # MOTAL softens the IDSW penalty to log10(IDSW); TrackEval keeps 0 for no switches.
    log_idsw = float(np.log10(idsw)) if idsw > 0 else 0.0
    return {
        "MOTA": (tp - fp - idsw) / gt_dets,
        "MOTP": motp_sum / max(1.0, tp),
        "MODA": (tp - fp) / gt_dets,
        "CLR_Re": tp / gt_dets,
        "CLR_Pr": tp / max(1.0, tp + fp),
        "MTR": counts["MT"] / num_gt_ids,
        "PTR": counts["PT"] / num_gt_ids,
        "MLR": counts["ML"] / num_gt_ids,
        "sMOTA": (motp_sum - fp - idsw) / gt_dets,
        "CLR_F1": tp / max(1.0, tp + 0.5 * fn + 0.5 * fp),
        "FP_per_frame": fp / max(1.0, counts["CLR_Frames"]),
        "MOTAL": (tp - fp - log_idsw) / gt_dets,
        "MOTP_sum": float(motp_sum),
        **{name: int(counts[name]) for name in SUMMED_FIELDS if name != "MOTP_sum"},
    }
