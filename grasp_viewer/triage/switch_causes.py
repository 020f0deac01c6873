"""Why each ID switch happened: one cause per switch, read off the trace and the ground truth.

The causes, tested in this order (the first that holds is the switch's cause; README "Causes of ID
switches" defines each for users):

- rebirth_after_gap: a new track was born on the object after it went unmatched for more than max_age
  frames; its previous track had been deleted.
- missed_detections: a new track was born on the object, which had no detection in at least one frame
  since it was last matched (with ground truth: no detection of the GT box at IoU >= 0.5; without: no
  match), while its previous track was still alive.
- degenerate_cloud: a voxel- or mask-IoU run where the object's detection and its previous track have
  boxes that overlap (0 < 2D IoU < 1) but a shape cue that cannot grade it: exactly 0 or 1, or exactly
  the 2D IoU (the empty_cloud=iou2d fallback of an empty cloud or mask).
- wrong_ocr: OCR (stage 3, matching on last observations) gave the detection to the new track.
- low_score_stage: the BYTE low-score stage gave it to the new track (the detection was below
  det_thresh and the stage decides on the geometric cue alone).
- appearance_tipped: the high stage gave it to the new track although the geometric cue favoured the
  previous track, and appearance favoured the new one (appearance outweighed the geometry in the total).
- direction_tipped: as appearance_tipped, with the motion-direction cue favouring the new track instead.
- prediction_drift: a new track was born although the object was detected in every frame: the previous
  track's prediction had left it (its geometric cue below the gate, or the track not a candidate).
- crossing_similar_depth / crossing_depth_separated: the geometric cue itself chose the new track, the
  detection overlapping both tracks' predictions (or the previous track taking another detection); split
  by the two tracks' predicted depths: separated when they differ by more than DEPTH_SEPARATION_VOXELS
  voxel edges (enough for voxel IoU to tell them apart), similar otherwise; crossing_unknown_depth
  without a depth state.
- unexplained: none of the above.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping, Sequence

from grasp_viewer.triage.compare import compare_runs
from grasp_viewer.triage.model import (
    CAUSES,
    CuePair,
    DiffReport,
    ObjectDetections,
    RunDigest,
    SwitchCause,
    SwitchEvent,
)
from tracker.trace import CUE_LABELS, GEOMETRIC_CUE

DEPTH_SEPARATION_VOXELS = 2.0
"""Predicted depths further apart than this many voxel edges are separated: the two objects' clouds
fall into different voxels, so voxel IoU can tell them apart."""


def missed_frames(
    frames: Sequence[int], gt_id: int, since: int, until: int, objects: ObjectDetections | None
) -> int:
    """Frames strictly between `since` and `until` (compared frames) where the GT object had no
    detection; without ground-truth objects, every frame in between (it went unmatched)."""
    between = [f for f in frames if since < f < until]
    if objects is None:
        return len(between)
    return sum(1 for f in between if gt_id not in objects.get(f, {}))


def _degenerate(pair: CuePair | None, cue: str) -> bool:
    """The pair's boxes overlap partly, but its shape cue (voxel or mask IoU) is exactly 0 or 1, or the
    pair's 2D IoU itself (the empty-shape fallback)."""
    if pair is None or cue not in pair.cues or "iou2d" not in pair.cues:
        return False
    shape, box = pair.cues[cue], pair.cues["iou2d"]
    return 0.0 < box < 1.0 and (shape in (0.0, 1.0) or shape == box)


def _favours_new(chosen: CuePair, previous: CuePair, cue: str) -> bool:
    new, old = chosen.cues.get(cue, math.nan), previous.cues.get(cue, math.nan)
    return math.isfinite(new) and math.isfinite(old) and new > old


def classify(event: SwitchEvent, config: Mapping, missed: int, voxel_size: float) -> SwitchCause:
    """The cause of one switch (see the module docstring). missed: missed_frames() of its object."""
    gap = event.decision_frame - event.prev_match_frame if event.prev_match_frame > 0 else 0
    max_age = int(config.get("max_age", 30))
    chosen, previous = event.chosen, event.previous
    geometric = GEOMETRIC_CUE[config.get("association", "iou2d")]
    if event.stage == "birth" and not event.prev_track_alive and gap > max_age:
        return SwitchCause("rebirth_after_gap", f"unmatched for {gap} frames > max_age {max_age}")
    if event.stage == "birth" and missed > 0:
        return SwitchCause("missed_detections", f"no detection in {missed} of the {gap - 1} frames before")
    if geometric != "iou2d" and _degenerate(previous, geometric):
        assert previous is not None
        return SwitchCause(
            "degenerate_cloud",
            f"with the previous track: 2D IoU {previous.cues['iou2d']:.3f}, "
            f"{CUE_LABELS[geometric]} {previous.cues[geometric]:.3f}",
        )
    if event.stage == "ocr":
        return SwitchCause("wrong_ocr", "matched on the new track's last observation")
    if event.stage == "low":
        score = event.detection.score if event.detection is not None else math.nan
        return SwitchCause("low_score_stage", f"detection score {score:.2f}, below det_thresh")
    same_stage = chosen is not None and previous is not None and previous.stage == chosen.stage
    if same_stage and event.stage == "high" and _favours_new(previous, chosen, geometric):
        assert chosen is not None and previous is not None
        for cue, cause in (("appearance", "appearance_tipped"), ("direction", "direction_tipped")):
            if _favours_new(chosen, previous, cue):
                detail = (
                    f"{geometric} {previous.cues[geometric]:.3f} (previous) > {chosen.cues[geometric]:.3f}"
                    f" (new); {cue} {chosen.cues[cue]:.3f} (new) > {previous.cues[cue]:.3f}"
                )
                return SwitchCause(cause, detail)
    if event.stage == "birth":
        value = (
            "not a candidate" if previous is None else f"{geometric} {previous.cues.get(geometric, 0):.3f}"
        )
        return SwitchCause("prediction_drift", f"previous track: {value}")
    overlaps_both = previous is not None and previous.cues.get("iou2d", 0.0) > 0.0
    if chosen is not None and (overlaps_both or event.prev_track_took >= 0):
        new, old = event.new_track, event.prev_track
        if new is None or old is None or not (math.isfinite(new.depth) and math.isfinite(old.depth)):
            return SwitchCause("crossing_unknown_depth", "no predicted depth")
        apart = abs(new.depth - old.depth)
        detail = f"predicted depths {new.depth:.2f} and {old.depth:.2f} ({apart / voxel_size:.1f} voxels)"
        if apart > DEPTH_SEPARATION_VOXELS * voxel_size:
            return SwitchCause("crossing_depth_separated", detail)
        return SwitchCause("crossing_similar_depth", detail)
    return SwitchCause("unexplained", "")


def explain_switches(
    diff: DiffReport, digests: Sequence[RunDigest], objects: ObjectDetections | None
) -> DiffReport:
    """The diff with every switch's cause filled in (digests: the compared runs, by name)."""
    by_name = {d.name: d for d in digests}
    runs = {}
    for name, run in diff.runs.items():
        digest = by_name[name]
        frames = sorted(digest.frames)
        events = tuple(
            dataclasses.replace(
                event,
                cause=classify(
                    event,
                    run.config,
                    missed_frames(frames, event.gt_id, event.prev_match_frame, event.decision_frame, objects),
                    digest.frames[event.decision_frame].voxel_size,
                ),
            )
            for event in run.events
        )
        runs[name] = dataclasses.replace(run, events=events)
    only_in = {name: tuple(e for e in runs[name].events if e.only_in_run) for name in diff.only_in}
    return dataclasses.replace(diff, runs=runs, only_in=only_in)


def explain_run(digest: RunDigest, objects: ObjectDetections | None = None) -> tuple[SwitchEvent, ...]:
    """One run's ID switches with their causes. The run is compared with itself: that builds each
    switch's decision facts, and the causes read only the switching run's own."""
    twin = dataclasses.replace(digest, name=f"{digest.name} (again)")
    diff = explain_switches(compare_runs([digest, twin], digest.name, objects), [digest, twin], objects)
    return diff.runs[digest.name].events


def cause_counts(events: Sequence[SwitchEvent]) -> Counter[str]:
    """How many switches each cause explains (causes in CAUSES order; the unclassified as '?')."""
    counts = Counter(e.cause.cause if e.cause is not None else "?" for e in events)
    return Counter({c: counts[c] for c in [*CAUSES, "?"] if counts[c]})
