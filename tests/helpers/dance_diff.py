"""A whole diff with everything the report draws: the dance scenario (eight near-identical dancers) tracked
with each of the three cues, 60 frames, traced once per test session. Every run makes ID switches of
several causes and fragmentations, and the diff carries CLEAR's matches and present boxes (about 20 s
on two cores: share it, a module-scoped fixture)."""

from __future__ import annotations

from pathlib import Path

from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.triage.model import DiffReport
from grasp_viewer.triage.runs import parse_runs
from grasp_viewer.triage.service import diff_sequence, one_sequence
from tracker.config import GRASPTRACK

SCENE, FRAMES, RUNS = "dance", 60, "iou2d,mask_iou,voxel"


def dance_diff(folder: Path) -> DiffReport:
    """The diff, with nothing recorded or cached (its scratch folder, removed after it, goes in `folder`)."""
    options = RunOptions(frames=FRAMES, progress=False)
    runs = parse_runs(RUNS, TrackerChoice("grasptrack", GRASPTRACK))
    compared = diff_sequence(
        one_sequence(SCENE, options),
        runs,
        PerceptionChoice(no_cache=True),
        recording_path=folder / f"{SCENE}__diff.rrd",
        mode=None,
        options=options,
    )
    assert compared is not None
    return compared.report
