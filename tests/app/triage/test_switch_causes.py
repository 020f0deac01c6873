"""The cause of each ID switch: every cause on a hand-built switch that has exactly that cause, the order
in which they are tested, and the causes on the synthetic turnback scene."""

from __future__ import annotations

import dataclasses
import math

import pytest

from grasp_viewer.triage.model import CAUSE_CODES, CAUSES, CuePair, DetectionFacts, SwitchEvent, TrackFacts
from grasp_viewer.triage.switch_causes import cause_counts, classify, explain_run, missed_frames
from tests.helpers.shared_data import REPO
from tests.helpers.turnback import scene_comparison, traced_scene

CONFIG = {"max_age": 30, "association": "voxel"}
VOXEL = 0.2


def pair(stage: str, track: int, **cues: float) -> CuePair:
    return CuePair(stage, 0, track, dict(cues))


def switch(**changes: object) -> SwitchEvent:
    """A switch at frame 40 of GT 1 from track 1 to track 2, decided in the high stage by the geometric cue
    alone (a crossing of two tracks 1 m apart in depth); `changes` make it another case."""
    base = SwitchEvent(
        run="voxel",
        frame=40,
        gt_id=1,
        prev_track_id=1,
        new_track_id=2,
        prev_match_frame=39,
        decision_frame=40,
        only_in_run=True,
        det_row=0,
        stage="high",
        detection=DetectionFacts(0, (0.0, 0.0, 10.0, 20.0), 0.9, 5.0, 0.0, -1, {}),
        occluder=None,
        chosen=pair("high", 2, iou2d=0.6, voxel_iou=0.5, direction=0.0, appearance=0.5, total=1.0),
        previous=pair("high", 1, iou2d=0.4, voxel_iou=0.3, direction=0.0, appearance=0.5, total=0.8),
        prev_track_alive=True,
        prev_track_took=-1,
        new_track=TrackFacts(2, 5.0, 1.0, 0.0),
        prev_track=TrackFacts(1, 6.0, 1.0, 0.0),
        other_run="iou2d",
        other_track_id=1,
        other_stage="high",
        other_chosen=None,
        other_switches=(),
        divergence_frame=40,
        decision_rows=(),
    )
    return dataclasses.replace(base, **changes)


CASES = {
    "rebirth_after_gap": (
        switch(stage="birth", chosen=None, previous=None, prev_track_alive=False, prev_match_frame=5),
        34,
    ),
    "missed_detections": (switch(stage="birth", chosen=None, previous=None, prev_match_frame=35), 3),
    "degenerate_cloud": (
        switch(previous=pair("high", 1, iou2d=0.45, voxel_iou=0.0, direction=0.0, appearance=0.5, total=0.5)),
        0,
    ),
    "wrong_ocr": (switch(stage="ocr", chosen=pair("ocr", 2, iou2d=0.5, voxel_iou=0.5), previous=None), 0),
    "low_score_stage": (
        switch(stage="low", chosen=pair("low", 2, iou2d=0.5, voxel_iou=0.5), previous=None),
        0,
    ),
    "appearance_tipped": (
        switch(
            chosen=pair("high", 2, iou2d=0.5, voxel_iou=0.3, direction=0.0, appearance=0.9, total=1.2),
            previous=pair("high", 1, iou2d=0.6, voxel_iou=0.5, direction=0.0, appearance=0.2, total=0.7),
        ),
        0,
    ),
    "direction_tipped": (
        switch(
            chosen=pair("high", 2, iou2d=0.5, voxel_iou=0.3, direction=0.5, appearance=0.2, total=1.0),
            previous=pair("high", 1, iou2d=0.6, voxel_iou=0.5, direction=-0.5, appearance=0.2, total=0.2),
        ),
        0,
    ),
    "prediction_drift": (
        switch(stage="birth", chosen=None, previous=pair("high", 1, iou2d=0.1, voxel_iou=0.05)),
        0,
    ),
    "crossing_similar_depth": (switch(prev_track=TrackFacts(1, 5.2, 1.0, 0.0)), 0),
    "crossing_depth_separated": (switch(), 0),
    "crossing_unknown_depth": (
        switch(new_track=TrackFacts(2, math.nan, 1.0, 0.0), prev_track=TrackFacts(1, math.nan, 1.0, 0.0)),
        0,
    ),
    "unexplained": (switch(previous=None), 0),
}


@pytest.mark.parametrize("cause", list(CAUSES))
def test_each_cause_on_a_switch_built_to_have_it(cause: str) -> None:
    event, missed = CASES[cause]
    assert classify(event, CONFIG, missed, VOXEL).cause == cause


def test_every_cause_has_a_case_and_a_readme_definition() -> None:

    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("### Causes of ID switches") :]
    assert set(CASES) == set(CAUSES)
    for cause in CAUSES:
        assert f"| `{cause}` | `{CAUSE_CODES[cause]}` |" in section, cause
    assert set(CAUSE_CODES) == set(CAUSES) and len(set(CAUSE_CODES.values())) == len(CAUSES)
    assert max(len(code) for code in CAUSE_CODES.values()) <= 8


def test_a_2d_run_never_blames_the_cloud() -> None:
    event, missed = CASES["degenerate_cloud"]
    assert classify(event, {**CONFIG, "association": "iou2d"}, missed, VOXEL).cause != "degenerate_cloud"


def test_a_mask_run_blames_a_mask_that_cannot_grade_the_pair() -> None:
    """Mask IoU 1 (or 0) where the boxes overlap partly: the mask cannot tell the pair from a perfect one.
    The same pair graded by its mask is not degenerate; a mask run never reads the voxel cue."""
    flat = switch(previous=pair("high", 1, iou2d=0.45, mask_iou=1.0, voxel_iou=0.3, total=1.0))
    graded = switch(previous=pair("high", 1, iou2d=0.45, mask_iou=0.62, voxel_iou=0.0, total=0.62))
    masks = {**CONFIG, "association": "mask_iou"}
    assert classify(flat, masks, 0, VOXEL).cause == "degenerate_cloud"
    assert "mask IoU 1.000" in classify(flat, masks, 0, VOXEL).detail
    assert classify(graded, masks, 0, VOXEL).cause != "degenerate_cloud"


def test_the_gap_must_exceed_max_age_for_a_rebirth() -> None:
    event, _ = CASES["rebirth_after_gap"]
    assert classify(event, {**CONFIG, "max_age": 40}, 0, VOXEL).cause == "prediction_drift"


def test_missed_frames_count_frames_without_the_objects_detection() -> None:
    frames = list(range(1, 11))
    objects = {f: {1: 0} for f in frames if f not in (4, 5)}
    assert missed_frames(frames, 1, 2, 8, objects) == 2
    assert missed_frames(frames, 1, 2, 8, None) == 5  # without GT: every unmatched frame


def test_the_turnback_scene_switches_are_explained() -> None:
    diff = scene_comparison()
    events = [e for run in diff.runs.values() for e in run.events]
    causes = {(e.run, e.frame, e.gt_id): e.cause.cause for e in events if e.cause is not None}
    # Turning back, the KF's velocity carries the predictions past each other: direction (OCM/DOCM)
    # outweighs the geometric cue in the 2D run. The voxel run's switches are counted at frame 32, where
    # its new track is first reported; they were decided at 29 and 30: GT 1's detection started a track
    # although its previous track's box overlapped it at 2D IoU 0.67 (its prompted mask had left the
    # person: voxel IoU 0, which box IoU would not have let happen), and GT 2's went to the near person's
    # track, 5 m apart, where the mask alone would have kept it.
    assert causes == {
        ("iou2d", 30, 1): "direction_tipped",
        ("iou2d", 30, 2): "direction_tipped",
        ("voxel", 32, 1): "degenerate_cloud",
        ("voxel", 32, 2): "crossing_depth_separated",
    }
    voxel = {e.gt_id: e for e in diff.runs["voxel"].events}
    assert (voxel[1].decision_frame, voxel[1].stage, voxel[2].decision_frame, voxel[2].stage) == (
        29,
        "birth",
        30,
        "high",
    )
    assert voxel[1].counterfactual["iou2d"] == "kept" and voxel[2].counterfactual["mask_iou"] == "kept"
    assert cause_counts(diff.runs["voxel"].events) == {"degenerate_cloud": 1, "crossing_depth_separated": 1}


def test_one_run_explained_alone_gets_the_same_causes() -> None:
    run = traced_scene()["voxel"]
    alone = {(e.frame, e.gt_id): e.cause for e in explain_run(run.digest())}
    paired = {(e.frame, e.gt_id): e.cause for e in scene_comparison().runs["voxel"].events}
    assert alone == paired
