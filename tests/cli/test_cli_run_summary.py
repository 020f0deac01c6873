"""What `grasp-viewer run` says about the geometry it used: the voxel size and its unit, the empty clouds,
and an assumed camera; and that the recording keeps the same facts."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli
from tests.helpers.recording_queries import depth_quality_series


def summary(out: str) -> str:
    """The run's summary lines with rich's wrapping undone."""
    return " ".join(out.split())


def test_voxel_size_unit_and_empty_clouds_are_printed(capsys, tmp_path: Path, cache: Path) -> None:
    base = ("run", "demo", "--frames", "8", "--no-record", "--no-progress", "--out", tmp_path)
    code, out, err = run_cli(capsys, *base)
    assert code == 0, err
    # Chosen per frame from the objects' depth: the median edge, its range, and the rule.
    pattern = (
        r"voxels ([0-9.]+) m median per frame \(([0-9.]+)-([0-9.]+) m\): 3 px at the median depth of each "
        r"frame's objects \(voxel_footprint_px\); empty clouds "
    )
    line = re.search(pattern, summary(out))
    assert line is not None, summary(out)
    low, median, high = float(line.group(2)), float(line.group(1)), float(line.group(3))
    assert 0 < low <= median <= high
    assert "depth valid " in summary(out) and "voxels per object; overlapping pairs " in summary(out)
    code, out, _ = run_cli(capsys, *base, "--voxel-size", "0.1")
    assert "voxels 0.1 m (voxel_size); empty clouds " in summary(out)
    code, out, _ = run_cli(capsys, *base, "--association", "iou2d")
    assert "voxels" not in out


def tiny_sequence(tmp_path: Path) -> tuple[Path, Path]:
    """A 3-frame sequence without images or intrinsics, and a detections file for it."""
    sequence = tmp_path / "seq"
    sequence.mkdir()
    (sequence / "seqinfo.ini").write_text(
        "[Sequence]\nname=seq\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    dets = tmp_path / "det.txt"
    dets.write_text(
        "".join(f"{f},-1,10,5,12,30,0.9,-1,-1,-1\n{f},-1,30,8,10,25,0.8,-1,-1,-1\n" for f in (1, 2, 3))
    )
    return sequence, dets


@pytest.mark.parametrize(
    ("flags", "note"),
    [
        ((), "assuming a 60 degree horizontal field of view (fx = fy = 55.4 px"),
        (("--fov", "70"), "assuming a 70 degree horizontal field of view (fx = fy = 45.7 px"),
        (("--camera", "fov", "--fov", "70"), None),
        (("--intrinsics", "50,50,32,24"), None),
    ],
)
def test_an_assumed_camera_is_said_and_recorded(
    capsys, tmp_path: Path, cache: Path, flags: tuple[str, ...], note: str | None
) -> None:
    sequence, dets = tiny_sequence(tmp_path)
    code, out, err = run_cli(capsys, "run", sequence, "--detections", dets, "--depth", "box-height",
                             "--masks", "box", "--no-appearance", "--record", "light", "--out",
                             tmp_path / "out", "--no-progress", *flags)  # fmt: skip
    assert code == 0, err
    # Named by what made it: the tracker's change, the providers chosen, a digest of the files and numbers.
    (path,) = (tmp_path / "out").glob("seq__grasptrack__appearance-off__depth-box-height_masks-box_*.rrd")
    recorded = open_recording(path).properties.run
    if note is None:
        assert "assuming" not in out and recorded["camera_note"] == ""
    else:
        assert f"seq: no camera intrinsics known; {note}" in summary(out)
        assert note in recorded["camera_note"]


def test_the_recording_keeps_voxel_size_and_cloud_counts(capsys, tmp_path: Path, cache: Path) -> None:
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "8", "--record", "light", "--out", tmp_path,
                           "--no-progress")  # fmt: skip
    assert code == 0, err
    recording = open_recording(tmp_path / "demo__grasptrack__frames-8.rrd")
    # Chosen per frame: the property is NaN beside the rule, each frame's trace has its own edge.
    assert np.isnan(recording.properties.voxel_size) and recording.properties.depth_unit == "m"
    edges = {recording.trace(int(f)).voxel_size for f in recording.frames}
    assert len(edges) > 1 and all(0.005 < e < 0.2 for e in edges)
    per_frame = [recording.cloud_stats(int(f)) for f in recording.frames]
    assert all(c is not None for c in per_frame)
    total = per_frame[0]
    for counts in per_frame[1:]:
        total = total + counts
    assert recording.logged_property("clouds") == total.summary()
    assert total.detections > 0 and recording.trace(5).clouds == per_frame[4]
    # The plots: one value per frame, the frame's own figures.
    frames, medians = depth_quality_series(recording, "median_voxels")
    assert frames.tolist() == recording.frames.tolist()
    np.testing.assert_array_equal(medians, [c.median_occupied_voxels for c in per_frame])
    _, empty = depth_quality_series(recording, "empty_clouds")
    assert empty.tolist() == [c.empty_detections + c.empty_tracks for c in per_frame]


def test_a_stage_that_cannot_match_is_said_in_one_line(capsys, tmp_path: Path, cache: Path) -> None:
    """Voxel OCR on clouds from another frame's relative depth (dance, --depth synthetic-mono,
    --ocr-track-cloud last_observed): the boxes offer candidates, voxel IoU lets none through. The run says
    so and names the way out; with it (the default) the stage matches and nothing is said. The recording
    keeps the counts the summary prints."""
    base = ("run", "dance", "--frames", "60", "--depth", "synthetic-mono", "--no-progress", "--out", tmp_path)
    code, out, err = run_cli(capsys, *base, "--record", "light", "--ocr-track-cloud", "last_observed")
    assert code == 0, err
    text = summary(out)
    assert "ocr" in text and " 0 past the gate, 0 matched" in text
    warning = next(line for line in out.splitlines() if "cannot match" in line)
    assert "the ocr stage's voxel IoU let none of its" in summary(out)
    assert "--ocr-track-cloud last_box_mask" in summary(out), warning
    (recording,) = tmp_path.glob("dance__grasptrack__ocr-track-cloud-last_observed*.rrd")
    recorded = open_recording(recording).logged_property("stages")
    assert (
        recorded is not None and recorded["ocr"]["past_gate"] == 0 and recorded["ocr"]["box_candidates"] > 0
    )
    code, out, err = run_cli(capsys, *base, "--no-record")
    assert code == 0, err
    assert "cannot match" not in out
    ocr = next(line for line in out.splitlines() if line.strip().startswith("ocr "))
    assert " 0 matched" not in ocr
