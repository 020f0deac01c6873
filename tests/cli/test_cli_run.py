"""`grasp-viewer run` on MOT folders with detection files: reference equality and bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.cli import run_cli
from tests.helpers.shared_data import MOT15, REFERENCE

CAMPUS = MOT15 / "TUD-Campus"


def rows(path: Path) -> list[list[float]]:
    return [[float(v) for v in line.split(",")] for line in path.read_text().splitlines()]


def tiny_sequence(tmp_path: Path) -> Path:
    """A 3-frame sequence folder with only its seqinfo.ini (runs on a detections file read no image)."""
    sequence = tmp_path / "seq"
    sequence.mkdir()
    (sequence / "seqinfo.ini").write_text(
        "[Sequence]\nname=seq\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    return sequence


def ocsort_on(capsys, sequence: Path, detections: Path, out: Path, *flags: object) -> tuple[int, str, str]:
    return run_cli(capsys, "run", sequence, "--preset", "ocsort", "--detections", detections, "--no-record",
                   "--out", out, "--no-progress", *flags)  # fmt: skip


@pytest.mark.shared("reference", "ocsort")
@pytest.mark.parametrize(("flags", "folder"), [((), "frcnn"), (("--byte",), "frcnn_byte")])
def test_ocsort_run_equals_the_reference_file(
    capsys, tmp_path: Path, flags: tuple[str, ...], folder: str
) -> None:
    code, out, err = run_cli(
        capsys,
        "run",
        CAMPUS,
        "--preset",
        "ocsort",
        "--detections",
        CAMPUS / "det" / "det_sort_frcnn.txt",
        "--det-thresh",
        "0.6",
        *flags,
        "--no-record",
        "--out",
        tmp_path,
        "--no-progress",
    )
    assert code == 0, err
    ours, reference = (
        rows(tmp_path / "TUD-Campus.txt"),
        rows(REFERENCE / "ocsort" / folder / "TUD-Campus.txt"),
    )
    assert len(ours) == len(reference)
    for mine, ref in zip(ours, reference, strict=True):
        assert mine[:2] == ref[:2]
        np.testing.assert_allclose(mine[2:6], ref[2:6], atol=1e-3)
    # With ground truth present the run prints the metrics table (the reference's HOTA 49.889 etc.).
    if folder == "frcnn":
        assert "49.889" in out and "58.774" in out and "69.243" in out


@pytest.mark.shared("mot15", "TUD-Campus")
def test_detection_file_run_reads_no_image(capsys, tmp_path: Path) -> None:
    """With --no-record and a detections file frames run 1..seqLength from seqinfo.ini, images unread:
    a copy of the sequence without img1/ still runs, and frames without detections advance the tracker."""
    sequence = tmp_path / "TUD-Campus"
    sequence.mkdir()
    shutil.copy(CAMPUS / "seqinfo.ini", sequence)
    dets = (CAMPUS / "det" / "det_sort_frcnn.txt").read_text().splitlines()
    gap = [line for line in dets if not line.startswith(("10,", "11,", "12,"))]  # frames 10-12 empty
    (tmp_path / "dets.txt").write_text("\n".join(gap) + "\n")
    code, _, err = ocsort_on(capsys, sequence, tmp_path / "dets.txt", tmp_path / "out")
    assert code == 0, err
    frames = {int(r[0]) for r in rows(tmp_path / "out" / "TUD-Campus.txt")}
    assert not frames & {10, 11, 12} and max(frames) == 71


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1,-1,10,abc,30,40,0.9,-1,-1,-1", ":2: 'abc' is not a number"),
        ("1,-1,10,20", ":2: detection line has 4 columns"),
        ("1,-1,10,20,-5,40,0.9,-1,-1,-1", ":2: box width -5 and height 40 must be positive"),
    ],
)
def test_malformed_detections_exit_2_with_one_line(capsys, tmp_path: Path, line: str, message: str) -> None:
    sequence = tiny_sequence(tmp_path)
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,20,30,40,0.9,-1,-1,-1\n" + line + "\n")
    code, _, err = ocsort_on(capsys, sequence, det, tmp_path / "out")
    assert code == 2
    assert err.count("\n") == 1 and message in err and str(det) in err
    assert not (tmp_path / "out").exists()


def test_unknown_sequence_and_bad_flags_exit_2(capsys, tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "run", tmp_path / "missing", "--no-record")
    assert code == 2 and "no such folder or file, and not a scenario" in err
    code, _, err = run_cli(capsys, "run", "demo", "--preset", "sort", "--no-record")
    assert code == 2 and "unknown preset 'sort'" in err
    code, _, err = run_cli(capsys, "run", "demo", "--record", "heavy")
    assert code == 2 and "--record must be one of compact, full, light, off" in err
    code, _, err = run_cli(capsys, "run", "demo", "--set", "colour=red", "--no-record")
    assert code == 2 and "--set 'colour=red'" in err


@pytest.mark.shared("mot15", "TUD-Campus")
def test_missing_images_named_when_a_recording_needs_them(capsys, tmp_path: Path) -> None:
    sequence = tmp_path / "TUD-Campus"
    sequence.mkdir()
    shutil.copy(CAMPUS / "seqinfo.ini", sequence)
    code, _, err = run_cli(
        capsys,
        "run",
        sequence,
        "--preset",
        "ocsort",
        "--detections",
        CAMPUS / "det" / "det_sort_frcnn.txt",
        "--record",
        "full",
        "--out",
        tmp_path / "o",
        "--no-progress",
    )
    assert code == 2 and "image folder img1/ is missing" in err and err.count("\n") == 1
