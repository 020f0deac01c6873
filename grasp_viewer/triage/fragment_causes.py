"""Why each fragmentation happened: a reason for every frame of its gap, read off the trace and the GT.

A fragmentation (CLEAR's Frag) is a ground-truth object tracked again after frames in which no reported
track covered it. Each frame of the gap gets the first of these reasons that holds (README "Causes of
fragmentations"):

- missed: the detector gave no detection of the object (none at IoU >= 0.5 with its GT box, matched one
  to one as diff.gt_detections does);
- dropped: its detection scored below what any stage takes (below low_score_thresh, or below det_thresh
  with BYTE off), so no stage saw it;
- unassociated: its detection reached the stages but no track took it (every cue below the gate, or no
  track near it); it may have started a new track;
- unreported: a track took it, but the tracker did not report that track this frame: OC-SORT's output
  rule reports a track only once its hit streak reaches min_hits, and a single missed frame restarts
  the streak (so one missed detection costs min_hits frames of tracking);
- off_target: a reported track took it, but the reported box (the filter's, not the detection's) misses
  the GT box at the evaluation's IoU 0.5;
- counted_for_another: the reported track covers the object, but the evaluation gave that track to
  another object it also covers (CLEAR keeps a track on the object it had).

The fragmentation's cause is the reason of most of its gap frames, ties going to the earlier reason.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Mapping, Sequence

import numpy as np

from grasp_viewer.triage.compare import GT_MATCH_IOU
from grasp_viewer.triage.model import (
    REASONS,
    DiffReport,
    ExplainedFragment,
    FrameDigest,
    ObjectDetections,
    RunDigest,
)
from tracker.cues import iou2d
from tracker.io.mot import GroundTruth
from tracker.metrics import FragmentEvent
from tracker.trace import DETECTION_TIER_DROPPED


def frame_reason(digest: FrameDigest, detection_row: int | None, gt_box: Sequence[float] | None) -> str:
    """The reason the object went untracked on one frame (detection_row: its detection, None if none)."""
    if detection_row is None:
        return "missed"
    if digest.tiers.size and digest.tiers[detection_row] == DETECTION_TIER_DROPPED:
        return "dropped"
    track_id = int(digest.taken.track_ids[detection_row])
    if track_id < 0:
        return "unassociated"
    reported = digest.reported[digest.reported[:, 4] == track_id]
    if reported.shape[0] == 0:
        return "unreported"
    if gt_box is not None and iou2d(reported[:1, :4], np.asarray([gt_box], float))[0, 0] >= GT_MATCH_IOU:
        return "counted_for_another"
    return "off_target"


def object_boxes(gt: GroundTruth) -> dict[int, dict[int, tuple[float, float, float, float]]]:
    """frame -> GT id -> its box x1, y1, x2, y2."""
    boxes: dict[int, dict[int, tuple[float, float, float, float]]] = {}
    for frame, gt_id, (x, y, w, h) in zip(
        gt.frames.tolist(), gt.ids.tolist(), gt.boxes.tolist(), strict=True
    ):
        boxes.setdefault(frame, {})[gt_id] = (x, y, x + w, y + h)
    return boxes


def explain_fragmentations(
    events: Sequence[FragmentEvent],
    frames: Mapping[int, FrameDigest],
    objects: ObjectDetections,
    gt_boxes: Mapping[int, Mapping[int, Sequence[float]]],
) -> tuple[ExplainedFragment, ...]:
    """Each fragmentation with its gap frames' reasons (objects: frame -> GT id -> detection row;
    gt_boxes: frame -> GT id -> x1, y1, x2, y2)."""
    explained = []
    for event in events:
        reasons: Counter[str] = Counter()
        for frame in range(event.prev_match_frame + 1, event.frame):
            digest = frames.get(frame)
            if digest is None:
                continue
            row = objects.get(frame, {}).get(event.gt_id)
            reasons[frame_reason(digest, row, gt_boxes.get(frame, {}).get(event.gt_id))] += 1
        explained.append(ExplainedFragment(event, dict(reasons)))
    return tuple(explained)


def explain_diff_fragments(
    diff: DiffReport, digests: Sequence[RunDigest], objects: ObjectDetections, gt: GroundTruth
) -> DiffReport:
    """The diff with each run's fragmentations explained (runs without fragmentation events, that is
    without ground truth, keep None)."""
    boxes = object_boxes(gt)
    runs = dict(diff.runs)
    for digest in digests:
        if digest.fragmentations is not None and digest.name in runs:
            fragments = explain_fragmentations(digest.fragmentations, digest.frames, objects, boxes)
            runs[digest.name] = dataclasses.replace(runs[digest.name], fragments=fragments)
    return dataclasses.replace(diff, runs=runs)


def fragment_counts(fragments: Sequence[ExplainedFragment]) -> Counter[str]:
    """How many fragmentations each cause explains (in REASONS order)."""
    counts = Counter(f.cause for f in fragments)
    return Counter({reason: counts[reason] for reason in REASONS if counts[reason]})
