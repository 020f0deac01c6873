"""`diff --runs`: two or three cues, each with TrackerConfig changes of its own, named by cue and changes;
anything else is one line naming --runs."""

from __future__ import annotations

import pytest

from grasp_viewer.run.choices import TrackerChoice
from grasp_viewer.triage.runs import parse_runs, runs_stem
from tracker.config import GRASPTRACK
from tracker.errors import InputError

BASE = TrackerChoice("grasptrack", GRASPTRACK)


def test_the_default_is_iou2d_against_voxel() -> None:
    runs = parse_runs(None, BASE)
    assert list(runs) == ["iou2d", "voxel"]
    assert (
        runs["iou2d"].config == GRASPTRACK.replace(association="iou2d") and runs["voxel"].config == GRASPTRACK
    )
    assert runs_stem(runs) == ""


def test_three_cues_and_changes_of_a_runs_own() -> None:
    runs = parse_runs("iou2d,mask_iou,voxel:voxel_size=0.05:ocr_track_cloud=last_observed", BASE)
    assert list(runs) == ["iou2d", "mask_iou", "voxel__ocr-track-cloud-last_observed_voxel-size-0.05"]
    last = runs["voxel__ocr-track-cloud-last_observed_voxel-size-0.05"].config
    assert last == GRASPTRACK.replace(voxel_size=0.05, ocr_track_cloud="last_observed")
    assert runs_stem(runs) == "__iou2d_vs_mask_iou_vs_voxel__ocr-track-cloud-last_observed_voxel-size-0.05"
    # The tracker flags' config is the base of every run.
    ocsort = TrackerChoice("ocsort", GRASPTRACK.replace(appearance=False))
    assert not parse_runs("iou2d,voxel", ocsort)["voxel"].config.appearance


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("voxel", "a diff compares two or three runs, not 1"),
        ("iou2d,mask_iou,voxel,voxel:voxel_size=0.1", "two or three runs, not 4"),
        ("chamfer,voxel", "'chamfer' must start with a cue, one of iou2d, mask_iou, voxel"),
        ("voxel,voxel", "the run 'voxel' is given twice"),
        ("voxel,voxel:size=2", "expected FIELD=VALUE with FIELD one of"),
        ("voxel,voxel:voxel_size=-1", "voxel_size must be positive"),
        ("iou2d,voxel:association=iou2d", "sets association twice"),
    ],
)
def test_anything_else_is_one_line_naming_runs(text: str, message: str) -> None:
    with pytest.raises(InputError) as error:
        parse_runs(text, BASE)
    assert str(error.value).startswith(f"--runs {text!r}: ") and message in str(error.value)
    assert "\n" not in str(error.value)
