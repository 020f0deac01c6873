"""Why each fragmentation happened: every reason on a hand-built frame that has exactly that reason, the
cause of a gap as the reason of most of its frames, and the diff of a synthetic scene explaining every
fragmentation CLEAR counts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.service import RunRequest, track
from grasp_viewer.triage.fragment_causes import explain_fragmentations, frame_reason
from grasp_viewer.triage.model import REASONS, ExplainedFragment, FrameDigest
from tests.helpers.cli import run_cli
from tracker.config import GRASPTRACK
from tracker.decisions import Decisions
from tracker.io.sources import open_sequences
from tracker.metrics import FragmentEvent

OBJECT = (100.0, 100.0, 140.0, 200.0)
"""The GT box of the object that goes untracked."""


def digest(tier: int = 2, taken_by: int = -1, reported: list[list[float]] | None = None) -> FrameDigest:
    """A frame with one detection on the object (its tier, the track that took it) and the reported
    tracks (x1, y1, x2, y2, id)."""
    return FrameDigest(
        frame=1,
        boxes=np.array([[*OBJECT, 0.9]]),
        depth=np.array([5.0]),
        occlusion=np.zeros(1),
        occluder=np.full(1, -1),
        stages=(),
        tracks={},
        taken=Decisions(np.array([taken_by]), ("high" if taken_by >= 0 else "",)),
        tiers=np.array([tier], np.int8),
        reported=np.array(reported or [], float).reshape(-1, 5),
    )


@pytest.mark.parametrize(
    ("frame", "row", "reason"),
    [
        (digest(), None, "missed"),
        (digest(tier=0), 0, "dropped"),
        (digest(tier=1), 0, "unassociated"),
        (digest(taken_by=3, reported=[[300, 100, 340, 200, 4]]), 0, "unreported"),
        (digest(taken_by=3, reported=[[130, 100, 170, 200, 3]]), 0, "off_target"),
        (digest(taken_by=3, reported=[[102, 100, 142, 200, 3]]), 0, "counted_for_another"),
    ],
)
def test_each_reason_on_a_frame_that_has_exactly_it(frame: FrameDigest, row: int | None, reason: str) -> None:
    assert frame_reason(frame, row, OBJECT) == reason


def test_the_cause_is_the_reason_of_most_gap_frames_and_ties_go_to_the_earlier() -> None:
    event = FragmentEvent(frame=6, gt_id=7, tracker_id=3, prev_tracker_id=3, prev_match_frame=1)
    frames = {1: digest(), 2: digest(), 3: digest(taken_by=3), 4: digest(taken_by=3), 5: digest(taken_by=3)}
    objects = {f: {7: 0} for f in (3, 4, 5)}  # frames 2 (and 1) have no detection of the object
    (explained,) = explain_fragmentations([event], frames, objects, {f: {7: OBJECT} for f in frames})
    assert explained.gap == 4
    assert explained.reasons == {"missed": 1, "unreported": 3}
    assert explained.cause == "unreported"
    tie = ExplainedFragment(event, {"unreported": 2, "missed": 2})
    assert tie.cause == "missed"
    assert list(REASONS) == [
        "missed",
        "dropped",
        "unassociated",
        "unreported",
        "off_target",
        "counted_for_another",
    ]


def test_diff_explains_every_fragmentation_clear_counts(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("COLUMNS", "250")  # tables unwrapped
    out = tmp_path / "out"
    args = ["diff", "crossing", "--frames", "60", "--record", "off", "--out", out, "--no-progress"]
    code, printed, err = run_cli(capsys, *args, "--json", out / "d.json")
    assert code == 0, err
    runs = json.loads((out / "d.json").read_text())["runs"]
    # CLEAR's own count, from the same run through the run service.
    (sequence,) = open_sequences("crossing", frames=60)
    outcome = track(
        RunRequest(sequence, GRASPTRACK.replace(association="iou2d"), PerceptionChoice(), progress=False)
    )
    assert outcome.metrics is not None
    assert len(runs["iou2d"]["fragmentations"]) == outcome.metrics["Frag"] > 0
    assert "causes of the fragmentations" in printed
    for name, run in runs.items():
        assert run["fragmentations"], f"{name}: no fragmentation in 60 frames: nothing was checked"
        for fragment in run["fragmentations"]:
            assert fragment["gap"] == fragment["frame"] - fragment["prev_match_frame"] - 1
            assert sum(fragment["reasons"].values()) == fragment["gap"]  # every gap frame has a reason
            assert REASONS[fragment["cause"]] in printed
