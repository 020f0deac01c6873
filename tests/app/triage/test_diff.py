"""grasp_viewer.triage.model on the turnback scene (tests/helpers/turnback.py), built to make each association
switch identities the other does not; and on hand-made digests for the divergence definition."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.triage.compare import compare_runs, gt_detections
from grasp_viewer.triage.model import DiffReport, FrameDigest, RunDigest
from grasp_viewer.triage.service import diff_notes
from tests.helpers.turnback import RUNS, SceneRun, scene_comparison, traced_scene
from tracker.decisions import BIRTH, Decisions, decisions
from tracker.io.mot import GroundTruth
from tracker.metrics import IdSwitchEvent
from tracker.trace import CUE_LABELS, GEOMETRIC_CUES


@pytest.fixture
def scene_runs() -> dict[str, SceneRun]:
    return traced_scene()


@pytest.fixture
def scene_diff() -> DiffReport:
    return scene_comparison()


def test_the_scene_makes_switches_only_one_run_makes(scene_diff: DiffReport) -> None:
    # The scene's purpose; if the tracker changes so that it no longer does, the other tests prove less.
    assert scene_diff.only_in["iou2d"] and scene_diff.only_in["voxel"]


def test_events_per_run_are_the_clear_id_switches(
    scene_runs: dict[str, SceneRun], scene_diff: DiffReport
) -> None:
    for name in RUNS:
        got = [
            (e.frame, e.gt_id, e.prev_track_id, e.new_track_id, e.prev_match_frame)
            for e in scene_diff.runs[name].events
        ]
        want = [
            (s.frame, s.gt_id, s.prev_tracker_id, s.new_tracker_id, s.prev_match_frame)
            for s in scene_runs[name].switches
        ]
        assert got == want
        assert scene_diff.runs[name].idsw == len(want)


def test_only_in_is_the_symmetric_difference(scene_runs: dict[str, SceneRun], scene_diff: DiffReport) -> None:
    keys = {name: {(s.frame, s.gt_id) for s in scene_runs[name].switches} for name in RUNS}
    for name, other in (RUNS, RUNS[::-1]):
        assert {e.key for e in scene_diff.only_in[name]} == keys[name] - keys[other]
        assert all(e.only_in_run == (e.key not in keys[other]) for e in scene_diff.runs[name].events)


def test_cue_values_are_the_traced_cost_matrices(
    scene_runs: dict[str, SceneRun], scene_diff: DiffReport
) -> None:
    checked = 0
    for name in RUNS:
        other = RUNS[1 - RUNS.index(name)]
        for event in scene_diff.runs[name].events:
            trace = scene_runs[name].frames[event.decision_frame - 1].trace
            # The event's detection is the one the new track took where it took the object.
            assert event.det_row == decisions(trace).row_of_track(event.new_track_id) >= 0
            pairs = [(event.chosen, trace), (event.previous, trace)]
            pairs.append((event.other_chosen, scene_runs[other].frames[event.decision_frame - 1].trace))
            for pair, source in pairs:
                if pair is None:
                    continue
                stage = source.stage(pair.stage)
                assert stage is not None
                i = int(np.flatnonzero(stage.det_rows == pair.det_row)[0])
                j = int(np.flatnonzero(stage.track_ids == pair.track_id)[0])
                assert pair.cues == {cue: matrix[i, j] for cue, matrix in stage.cues.items()}
                checked += 1
            if event.stage != BIRTH:
                assert event.chosen is not None and event.chosen.stage == event.stage
                stage = trace.stage(event.stage)
                assert stage is not None and [event.det_row, event.new_track_id] in stage.matches.tolist()
            for row in event.decision_rows:
                source = (
                    trace if row.run == name else scene_runs[other].frames[event.decision_frame - 1].trace
                )
                stage = source.stage(row.stage)
                assert stage is not None
                i = int(np.flatnonzero(stage.det_rows == row.det_row)[0])
                assert row.track_ids == tuple(stage.track_ids.tolist())
                assert {c: list(v) for c, v in row.cues.items()} == {
                    c: m[i].tolist() for c, m in stage.cues.items()
                }
            detection = event.detection
            assert detection is not None
            assert detection.depth == trace.detections.depth[event.det_row]
            assert detection.occlusion == trace.detections.occlusion[event.det_row]
    assert checked > 0


def test_json_is_strict_and_complete(scene_diff: DiffReport) -> None:
    payload = json.loads(json.dumps(scene_diff.to_json(), allow_nan=False))
    for name in RUNS:
        assert payload["runs"][name]["idsw"] == scene_diff.runs[name].idsw
        events = payload["runs"][name]["events"]
        assert [(e["frame"], e["gt_id"], e["prev_track_id"], e["new_track_id"]) for e in events] == [
            (e.frame, e.gt_id, e.prev_track_id, e.new_track_id) for e in scene_diff.runs[name].events
        ]
        assert [(e["frame"], e["gt_id"]) for e in payload["only_in"][name]] == [
            e.key for e in scene_diff.only_in[name]
        ]
    assert payload["config_differences"] == {"association": {"iou2d": "iou2d", "voxel": "voxel"}}


# --- the divergence definition on hand-made digests ---------------------------------------------------
def _digest(name: str, assigned: list[list[int]], switches: list[IdSwitchEvent] | None) -> RunDigest:
    """A run whose detection row r at frame t (1-based) went to track assigned[t-1][r] (-1: none); each
    frame has as many detections, side by side, as its list has entries."""
    run = RunDigest(name, {"association": name}, switches=switches)
    for index, ids in enumerate(assigned, start=1):
        count = len(ids)
        boxes = np.array([[50.0 * r, 0.0, 50.0 * r + 40, 80.0, 0.9] for r in range(count)]).reshape(-1, 5)
        taken = Decisions(np.array(ids, np.int64), tuple(BIRTH if t >= 0 else "" for t in ids))
        nan = np.full(count, np.nan)
        run.frames[index] = FrameDigest(index, boxes, nan, np.zeros(count), np.full(count, -1), (), {}, taken)
    return run


def test_divergence_is_the_streak_of_disagreement_before_the_switch() -> None:
    # Two objects on detections 0 and 1. Run A swaps their tracks from frame 3 on; run B never does.
    a = _digest("a", [[1, 2], [1, 2], [2, 1], [2, 1], [2, 1]], [IdSwitchEvent(3, 7, 1, 2, 2)])
    b = _digest("b", [[1, 2], [1, 2], [1, 2], [1, 2], [1, 2]], [])
    diff = compare_runs([a, b], "hand", objects={t: {7: 0, 8: 1} for t in range(1, 6)})
    (event,) = diff.only_in["a"]
    assert event.divergence_frame == 3
    assert diff.divergence_frames == (3, 4, 5)
    assert [(d.first_frame, d.last_frame, d.track_ids) for d in diff.divergences] == [
        (3, 5, {"a": 1, "b": 2}),
        (3, 5, {"a": 2, "b": 1}),
    ]


def test_frames_without_the_objects_detection_are_skipped_and_agreement_ends_the_streak() -> None:
    # Detection 1 is unassigned in A at frames 2-3 (a disagreement), the object is undetected at frame 4,
    # and A gives it a new track 3 at frame 5 where B keeps track 2: the streak runs 2..5, skipping 4.
    a = _digest("a", [[1, 2], [1, -1], [1, -1], [1], [1, 3]], [IdSwitchEvent(5, 8, 2, 3, 1)])
    b = _digest("b", [[1, 2], [1, 2], [1, 2], [1], [1, 2]], [])
    objects = {1: {8: 1}, 2: {8: 1}, 3: {8: 1}, 5: {8: 1}}
    (event,) = compare_runs([a, b], "hand", objects=objects).only_in["a"]
    assert event.divergence_frame == 2
    # Without GT the object's earlier detections are those its previous track took in run A: only
    # frame 1, where the runs agree, so the streak is the switch frame alone.
    (event,) = compare_runs([a, b], "hand").only_in["a"]
    assert event.divergence_frame == 5


def test_a_switch_where_the_runs_agree_goes_back_to_their_last_disagreement() -> None:
    # Run B makes A's change of track (1 -> 2 for the object on detection 0) two frames later.
    a = _digest("a", [[1, 2], [3, 1], [3, 1], [3, 1]], [IdSwitchEvent(2, 7, 1, 3, 1)])
    b = _digest("b", [[1, 2], [1, 3], [1, 3], [3, 1]], [IdSwitchEvent(4, 7, 1, 3, 3)])
    diff = compare_runs([a, b], "hand", objects={t: {7: 0} for t in range(1, 5)})
    assert diff.only_in["b"][0].divergence_frame == diff.only_in["a"][0].divergence_frame == 2


def test_no_divergence_when_the_runs_agree_up_to_the_switch() -> None:
    switch = IdSwitchEvent(2, 7, 1, 2, 1)
    a = _digest("a", [[1, 2], [2, 1]], [switch])
    b = _digest("b", [[1, 2], [2, 1]], [switch])
    diff = compare_runs([a, b], "hand", objects={1: {7: 0}, 2: {7: 0}})
    assert diff.only_in == {"a": (), "b": ()}
    assert diff.runs["a"].events[0].divergence_frame is None and diff.divergence_frames == ()


def test_a_switch_is_read_where_the_new_track_took_the_object() -> None:
    """CLEAR counts a newborn track's switch where it is first reported (min_hits frames on); the decision
    was at its birth. The object (GT 7 on detection 0) leaves track 1 at frame 3 for a new track 3, goes
    undetected at frame 4, and is counted at frame 6: the decision frame is 3, where the facts are read."""
    a = _digest("a", [[1, 2], [1, 2], [3, 2], [2], [3, 2], [3, 2]], [IdSwitchEvent(6, 7, 1, 3, 2)])
    b = _digest("b", [[1, 2], [1, 2], [1, 2], [2], [1, 2], [1, 2]], [])
    objects = {t: {7: 0} for t in (1, 2, 3, 5, 6)}
    (event,) = compare_runs([a, b], "hand", objects=objects).only_in["a"]
    assert (event.frame, event.decision_frame, event.det_row, event.stage) == (6, 3, 0, BIRTH)
    assert event.other_track_id == 1
    # A streak broken by another track: the object went to track 2 at frame 3 first, to 3 from frame 5.
    c = _digest("c", [[1, 2], [1, 2], [2, 1], [2], [3, 1], [3, 1]], [IdSwitchEvent(6, 7, 1, 3, 2)])
    (event,) = compare_runs([c, b], "hand", objects=objects).only_in["c"]
    assert event.decision_frame == 5
    # Without ground truth: the frames the new track took a detection, back to the last match.
    (event,) = compare_runs([a, b], "hand").only_in["a"]
    assert event.decision_frame == 5


def test_runs_on_different_detections_are_refused() -> None:
    a = _digest("a", [[1, 2]], None)
    b = _digest("b", [[1]], None)
    with pytest.raises(ValueError, match="different detections at frame 1"):
        compare_runs([a, b], "hand")


def test_without_gt_there_are_no_events_only_divergences() -> None:
    diff = compare_runs([_digest("a", [[1, 2], [2, 1]], None), _digest("b", [[1, 2], [1, 2]], None)], "hand")
    assert not diff.has_gt and diff.runs["a"].idsw is None and diff.runs["a"].events == ()
    assert diff.first_divergence == 2


def test_gt_detections_match_by_iou_and_skip_what_clear_ignores() -> None:
    digest = _digest("a", [[1, 2, 3]], None).frames[1]
    boxes = digest.boxes[:, :4]
    xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)
    xywh[2, 0] += 30.0  # GT 3 overlaps detection 2 by IoU < 0.5
    gt = GroundTruth(
        frames=np.ones(4, np.int64),
        ids=np.array([1, 2, 3, 4]),
        boxes=np.concatenate([xywh, xywh[:1]]),
        consider=np.array([1.0, 1.0, 1.0, 1.0]),
        classes=np.array([1.0, 1.0, 1.0, 8.0]),  # GT 4, a distractor on detection 0, is not evaluated
        visibility=np.ones(4),
        source=Path("gt.txt"),
        columns=9,
    )
    assert gt_detections(gt, {1: digest}, "MOT17") == {1: {1: 0, 2: 1}}


def test_the_recordings_difference_log_has_every_switch_with_its_verdicts(scene_diff: DiffReport) -> None:
    """One line per switch of every run at its frame, with what each geometric cue would have done; a
    warning where only that run makes it."""
    notes = diff_notes(scene_diff)
    events = [e for run in scene_diff.runs.values() for e in run.events]
    assert events and any(e.only_in_run for e in events)
    for e in events:
        head = f"GT {e.gt_id} track {e.prev_track_id} -> {e.new_track_id} ({e.stage})"
        found = [n for n in notes if n.frame == e.frame and head in n.text and e.run in n.text]
        assert len(found) == 1, head
        verdicts = ", ".join(f"{CUE_LABELS[c]} {e.counterfactual[c]}" for c in GEOMETRIC_CUES)
        assert found[0].text.endswith(f"with another cue: {verdicts}")
        assert found[0].level == ("WARN" if e.only_in_run else "INFO")
        assert found[0].text.startswith("only in" if e.only_in_run else "in ")
    assert len(notes) == len(events) + len(scene_diff.divergences)
    assert [n.frame for n in notes] == sorted(n.frame for n in notes)
