"""Two tracker runs on the same detections, compared: the ID switches only one run makes, where the runs'
assignments diverge, and the cue values behind each decision. Plain data in (each run's per-frame
digest of its FrameTrace, its ID switches against ground truth), a DiffReport out (model.py); no CLI,
no Rerun.

Both runs saw the same detections (the same rows of the same cached perception), so a detection row is
a key common to both. What a run did with it at a frame: the track it was matched to or started, and
which stage decided (high, low, ocr, or birth).

Divergence. A correspondence between the two runs' track ids is built frame by frame, in frame order:
at frame t, a detection that run A assigns to track a and run B to track b pairs a with b, if neither is
paired yet (each id pairs once, for good). The runs *agree* about a detection at frame t when both leave
it unassigned or assign it to paired tracks (pairs made at t included); they *disagree* otherwise (one
assigns it and the other does not, or a or b is paired with another track). The divergence frame of an
ID switch (frame f, GT id g) is the first frame of the latest streak of frames, up to and including f,
in which the runs disagree about g's detection: usually the streak that ends at f; when the runs agree
at f (e.g. the other run made the same change of track a few frames earlier), the last streak before
it. Frames where g has no detection are skipped (they neither extend nor end a streak). None when the
runs never disagree about g's detection up to f.
g's detection at frame t < f: with ground truth, the detection that a maximum-IoU one-to-one matching
(IoU >= 0.5) between the frame's evaluated GT boxes and its detections gives g; without it (recordings
carry no GT boxes), the detection the switch's previous track took in the switching run. At f itself
it is the detection the new track took.
"""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_viewer.triage.model import (
    CuePair,
    CueRow,
    DetectionFacts,
    DiffReport,
    Divergence,
    FrameDigest,
    ObjectDetections,
    RunDigest,
    RunSummary,
    SwitchEvent,
)
from tracker.config import TrackerConfig
from tracker.counterfactual import verdict
from tracker.cues import iou2d
from tracker.hungarian import linear_sum_assignment
from tracker.io.mot import GroundTruth
from tracker.metrics import IdSwitchEvent
from tracker.metrics.preprocess import PEDESTRIAN, Benchmark, infer_benchmark, parse_benchmark
from tracker.trace import CUE_LABELS, GEOMETRIC_CUES, StageTrace

GT_MATCH_IOU = 0.5
"""IoU a GT box and a detection need to be the same object (CLEAR's threshold)."""


def gt_detections(
    gt: GroundTruth,
    frames: Mapping[int, FrameDigest],
    benchmark: Benchmark | str | None = None,
    sequence_name: str = "",
) -> dict[int, dict[int, int]]:
    """Each evaluated GT object's detection per frame (see the module docstring). Evaluated: the rows
    the benchmark's CLEAR keeps (consider flag set; outside MOT15, pedestrians only)."""
    rules = infer_benchmark(sequence_name, gt) if benchmark is None else parse_benchmark(benchmark)
    kept = gt.consider.astype(np.int64) != 0
    if rules != Benchmark.MOT15:
        kept &= gt.classes == PEDESTRIAN
    out: dict[int, dict[int, int]] = {}
    for frame, digest in frames.items():
        rows = np.flatnonzero(kept & (gt.frames == frame))
        if rows.size == 0 or digest.boxes.shape[0] == 0:
            continue
        xywh = gt.boxes[rows]
        boxes = np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1)
        overlap = iou2d(boxes, digest.boxes[:, :4])
        gt_index, det_rows = linear_sum_assignment(overlap, maximize=True)
        good = overlap[gt_index, det_rows] >= GT_MATCH_IOU
        pairs = zip(gt_index[good], det_rows[good], strict=True)
        out[frame] = {int(gt.ids[rows[g]]): int(d) for g, d in pairs}
    return out


# --- the comparison -----------------------------------------------------------------------------------
@dataclass
class _Agreement:
    """Per frame, per detection row: whether the runs agree about it (see the module docstring)."""

    agrees: dict[int, np.ndarray]
    disagreements: list[tuple[int, int, int]]
    """(frame, track in the first run, track in the second run) for each disagreement, frame order."""


def _agreement(first: RunDigest, second: RunDigest, frames: Sequence[int]) -> _Agreement:
    pairs_first: dict[int, int] = {}
    pairs_second: dict[int, int] = {}
    agrees: dict[int, np.ndarray] = {}
    disagreements: list[tuple[int, int, int]] = []
    for frame in frames:
        a_ids, b_ids = first.frames[frame].taken.track_ids, second.frames[frame].taken.track_ids
        agree = np.ones(a_ids.shape[0], bool)
        for row, (a, b) in enumerate(zip(a_ids.tolist(), b_ids.tolist(), strict=True)):
            if a >= 0 and b >= 0 and a not in pairs_first and b not in pairs_second:
                pairs_first[a], pairs_second[b] = b, a
            if (a < 0) != (b < 0) or (a >= 0 and pairs_first.get(a) != b):
                agree[row] = False
                disagreements.append((frame, a, b))
        agrees[frame] = agree
    return _Agreement(agrees, disagreements)


def _divergences(agreement: _Agreement, frames: Sequence[int], names: tuple[str, str]) -> list[Divergence]:
    """Group disagreements by their pair of tracks into streaks of consecutive compared frames."""
    position = {f: i for i, f in enumerate(frames)}
    open_spans: dict[tuple[int, int], list[int]] = {}
    spans: list[tuple[tuple[int, int], list[int]]] = []
    for frame, a, b in agreement.disagreements:
        span = open_spans.get((a, b))
        if span is not None and position[frame] - position[span[-1]] <= 1:
            if span[-1] != frame:
                span.append(frame)
            continue
        span = [frame]
        open_spans[(a, b)] = span
        spans.append(((a, b), span))
    out = [Divergence(span[0], span[-1], len(span), {names[0]: a, names[1]: b}) for (a, b), span in spans]
    return sorted(out, key=lambda d: (d.first_frame, d.last_frame, tuple(d.track_ids.values())))


def _cue_pair(row: int, track_id: int, stages: Iterable[StageTrace]) -> CuePair | None:
    """The pair's cue values in the first of `stages` that holds both."""
    for stage in stages:
        rows = np.flatnonzero(stage.det_rows == row)
        cols = np.flatnonzero(stage.track_ids == track_id)
        if rows.size and cols.size:
            i, j = int(rows[0]), int(cols[0])
            return CuePair(stage.name, row, track_id, {k: float(v[i, j]) for k, v in _ordered(stage.cues)})
    return None


_CUE_ORDER = {name: i for i, name in enumerate(CUE_LABELS)}


def _ordered(cues: Mapping[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """The cues in display order (unknown names last)."""
    return sorted(cues.items(), key=lambda kv: _CUE_ORDER.get(kv[0], len(_CUE_ORDER)))


def _decision_pair(digest: FrameDigest, row: int) -> CuePair | None:
    """The detection with the track it went to, in the stage that decided (None: birth or unassigned)."""
    stage = next((s for s in digest.stages if s.name == digest.taken.decided_by[row]), None)
    return None if stage is None else _cue_pair(row, int(digest.taken.track_ids[row]), [stage])


def _cue_rows(run: str, digest: FrameDigest, row: int) -> list[CueRow]:
    out = []
    for stage in digest.stages:
        hits = np.flatnonzero(stage.det_rows == row)
        if not hits.size:
            continue
        i = int(hits[0])
        matched = stage.matches[stage.matches[:, 0] == row, 1]
        out.append(
            CueRow(
                run=run,
                stage=stage.name,
                det_row=row,
                track_ids=tuple(int(t) for t in stage.track_ids),
                cues={k: tuple(float(x) for x in v[i]) for k, v in _ordered(stage.cues)},
                gate=tuple(bool(g) for g in stage.gate[i]),
                matched_track=int(matched[0]) if matched.size else -1,
            )
        )
    return out


def _detection(row: int, digests: Mapping[str, FrameDigest]) -> DetectionFacts:
    digest = next(iter(digests.values()))
    box = digest.boxes[row]
    return DetectionFacts(
        row=row,
        box=(float(box[0]), float(box[1]), float(box[2]), float(box[3])),
        score=float(box[4]),
        depth=float(digest.depth[row]),
        occlusion=float(digest.occlusion[row]),
        occluder_row=int(digest.occluder[row]),
        track_ids={name: int(d.taken.track_ids[row]) for name, d in digests.items()},
    )


def _object_rows(
    switch: IdSwitchEvent, run: RunDigest, frames: Sequence[int], objects: ObjectDetections | None
) -> Iterator[tuple[int, int]]:
    """(frame, detection row) of the switch's GT object at each frame up to the switch where it has a
    detection, latest first (lazily: the search stops where the streak does)."""
    new_row = run.frames[switch.frame].taken.row_of_track(switch.new_tracker_id)
    if new_row >= 0:
        yield switch.frame, new_row
    for frame in reversed(frames[: bisect.bisect_left(frames, switch.frame)]):
        if objects is not None:
            row = objects.get(frame, {}).get(switch.gt_id, -1)
        else:
            row = run.frames[frame].taken.row_of_track(switch.prev_tracker_id)
        if row >= 0:
            yield frame, row


def _decision_frame(
    switch: IdSwitchEvent, run: RunDigest, frames: Sequence[int], objects: ObjectDetections | None
) -> int:
    """The first frame of the new track's streak on the switch's object, after the object's last match
    to its previous track: walking back from the switch, frames where the object's detection (its GT
    match; without ground truth, whatever the new track took) went to the new track, frames without the
    object's detection passed over."""
    decided = switch.frame
    earlier = frames[
        bisect.bisect_right(frames, switch.prev_match_frame) : bisect.bisect_left(frames, switch.frame)
    ]
    for frame in reversed(earlier):
        taken = run.frames[frame].taken
        if objects is not None:
            row = objects.get(frame, {}).get(switch.gt_id, -1)
            if row < 0:
                continue
            if int(taken.track_ids[row]) != switch.new_tracker_id:
                break
        elif taken.row_of_track(switch.new_tracker_id) < 0:
            break
        decided = frame
    return decided


def _divergence_frame(rows: Iterable[tuple[int, int]], agreement: _Agreement) -> int | None:
    """rows: (frame, detection of the object), latest first."""
    start = None
    for frame, row in rows:
        if not agreement.agrees[frame][row]:
            start = frame
        elif start is not None:
            break
    return start


def _event(
    switch: IdSwitchEvent,
    run: RunDigest,
    other: RunDigest,
    only: bool,
    frames: Sequence[int],
    agreement: _Agreement,
    objects: ObjectDetections | None,
    config: TrackerConfig | None,
) -> SwitchEvent:
    decided = _decision_frame(switch, run, frames, objects)
    digest, other_digest = run.frames[decided], other.frames[decided]
    row = digest.taken.row_of_track(switch.new_tracker_id)
    prev = switch.prev_tracker_id
    known = row >= 0
    stage = digest.taken.decided_by[row] if known else ""
    both = {run.name: digest, other.name: other_digest}
    detection = _detection(row, both) if known else None
    occluded = detection is not None and detection.occluder_row >= 0
    occluder = _detection(detection.occluder_row, both) if occluded else None
    return SwitchEvent(
        run=run.name,
        frame=switch.frame,
        gt_id=switch.gt_id,
        prev_track_id=prev,
        new_track_id=switch.new_tracker_id,
        prev_match_frame=switch.prev_match_frame,
        decision_frame=decided,
        only_in_run=only,
        det_row=row,
        stage=stage,
        detection=detection,
        occluder=occluder,
        chosen=_decision_pair(digest, row) if known else None,
        previous=_cue_pair(row, prev, digest.stages) if known else None,
        prev_track_alive=prev in digest.tracks,
        prev_track_took=digest.taken.row_of_track(prev),
        new_track=digest.tracks.get(switch.new_tracker_id),
        prev_track=digest.tracks.get(prev),
        other_run=other.name,
        other_track_id=int(other_digest.taken.track_ids[row]) if known else -1,
        other_stage=other_digest.taken.decided_by[row] if known else "",
        other_chosen=_decision_pair(other_digest, row) if known else None,
        other_switches=tuple(
            (s.frame, s.prev_tracker_id, s.new_tracker_id)
            for s in other.switches or ()
            if s.gt_id == switch.gt_id
        ),
        divergence_frame=(
            _divergence_frame(_object_rows(switch, run, frames, objects), agreement) if known else None
        ),
        decision_rows=tuple(_cue_rows(run.name, digest, row) + _cue_rows(other.name, other_digest, row))
        if known
        else (),
        counterfactual={
            cue: verdict(digest.stages, stage, row, prev, switch.new_tracker_id, cue, config)
            for cue in GEOMETRIC_CUES
        }
        if known and stage and config is not None
        else dict.fromkeys(GEOMETRIC_CUES, "unknown"),
    )


def _divergence_order(divergence: Divergence) -> tuple[int, int, tuple[str, ...], tuple[int, ...]]:
    return (
        divergence.first_frame,
        divergence.last_frame,
        tuple(divergence.track_ids),
        tuple(divergence.track_ids.values()),
    )


def _tracker_config(values: Mapping[str, Any]) -> TrackerConfig | None:
    """The run's tracker config, for its counterfactuals: its known fields (a recording from another
    version may name others); None when they do not make a config."""
    known = {f.name for f in dataclasses.fields(TrackerConfig)}
    try:
        return TrackerConfig(**{k: v for k, v in values.items() if k in known})
    except (TypeError, ValueError):
        return None


def compare_runs(
    runs: Sequence[RunDigest], sequence: str, objects: ObjectDetections | None = None
) -> DiffReport:
    """Compare two or three runs over the frames all of them have. Each run is compared with one
    counterpart, the first run with the second and every other with the first: a switch's other-run
    facts and divergence are against it, and the divergences are the first run's against each other.
    A switch is only in its run when no other run makes it. objects: gt_detections() when the sequence
    has ground truth (else the divergence of a switch follows the switching run's previous track).

    Raises ValueError when the runs saw different detections at a frame (not the same perception).
    """
    if not 2 <= len(runs) <= 3:
        raise ValueError(f"a diff compares two or three runs, not {len(runs)}")
    first = runs[0]
    frames = sorted(set.intersection(*(set(run.frames) for run in runs)))
    for frame in frames:
        a = first.frames[frame].boxes
        for run in runs[1:]:
            b = run.frames[frame].boxes
            if a.shape != b.shape or not np.array_equal(a, b):
                raise ValueError(
                    f"the runs saw different detections at frame {frame} (not the same perception)"
                )
    agreements = {run.name: _agreement(first, run, frames) for run in runs[1:]}
    summaries: dict[str, RunSummary] = {}
    only_in: dict[str, tuple[SwitchEvent, ...]] = {}
    compared = set(frames)
    for run in runs:
        other = runs[1] if run is first else first
        agreement = agreements[other.name if run is first else run.name]
        switches = [s for s in run.switches or () if s.frame in compared]
        elsewhere = {(s.frame, s.gt_id) for o in runs if o is not run for s in o.switches or ()}
        config = _tracker_config(run.config)
        events = tuple(
            _event(s, run, other, (s.frame, s.gt_id) not in elsewhere, frames, agreement, objects, config)
            for s in switches
        )
        idsw = None if run.switches is None else len(events)
        summaries[run.name] = RunSummary(
            run.name,
            run.config,
            len(run.frames),
            idsw,
            events,
            run.clouds,
            stages=run.stages,
            matches=run.matches,
        )
        only_in[run.name] = tuple(e for e in events if e.only_in_run)
    divergences = [
        d for run in runs[1:] for d in _divergences(agreements[run.name], frames, (first.name, run.name))
    ]
    disagreeing = {f for agreement in agreements.values() for f, _, _ in agreement.disagreements}
    return DiffReport(
        sequence=sequence,
        runs=summaries,
        only_in=only_in,
        divergences=tuple(sorted(divergences, key=_divergence_order)),
        divergence_frames=tuple(sorted(disagreeing)),
        divergence_basis="ground truth" if objects is not None else "tracks",
        frames_compared=len(frames),
        present=first.present,
    )
