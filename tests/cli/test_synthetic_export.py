"""`grasp-viewer scenarios export|list`: a MOT folder readable by tracker.io.mot, written atomically."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.cli import run_cli
from tracker.errors import InputError
from tracker.io.mot import read_detections, read_ground_truth, read_seqinfo
from tracker.io.synthetic import load_scenario
from tracker.io.synthetic.export import depth_to_millimetres, export_mot_folder

FRAMES = 3


def test_export_writes_a_readable_mot_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(
        capsys, "scenarios", "export", "crossing", tmp_path, "--frames", FRAMES, "--seed", 3, "--no-progress"
    )
    assert code == 0, err
    folder = tmp_path / "crossing"
    assert "wrote" in out and sorted(p.name for p in tmp_path.iterdir()) == ["crossing"]
    sequence = load_scenario("crossing", seed=3, frames=FRAMES)
    assert read_seqinfo(folder / "seqinfo.ini") == sequence.info

    gt, expected = read_ground_truth(folder / "gt" / "gt.txt"), sequence.ground_truth
    np.testing.assert_array_equal(gt.frames, expected.frames)
    np.testing.assert_array_equal(gt.ids, expected.ids)
    np.testing.assert_allclose(gt.boxes, expected.boxes, atol=1e-3)
    np.testing.assert_allclose(gt.visibility, expected.visibility, atol=1e-5)
    detections = read_detections(folder / "det" / "det.txt")
    for frame in range(1, FRAMES + 1):
        np.testing.assert_allclose(detections.frame(frame), sequence.detections(frame), atol=1e-3)

    for frame in range(1, FRAMES + 1):
        name = f"{frame:06d}"
        image = cv2.imread(str(folder / "img1" / f"{name}.jpg"))[..., ::-1]
        assert np.abs(image.astype(int) - sequence.image(frame)).mean() < 4.0
        depth = cv2.imread(str(folder / "depth" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16
        np.testing.assert_array_equal(depth, depth_to_millimetres(sequence.depth(frame)))
        valid = depth > 0
        np.testing.assert_allclose(depth[valid] / 1000.0, sequence.depth(frame)[valid], atol=5e-4)
        masks = cv2.imread(str(folder / "masks" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(masks, sequence.frame(frame).instance_ids)
    readme = (folder / "README.txt").read_text()
    assert "depth/000001.png" in readme and "millimetres" in readme and "masks/" in readme
    assert (folder / "camera.txt").read_text().startswith("RotationMatrices")


def test_an_existing_folder_needs_overwrite(tmp_path: Path) -> None:
    sequence = load_scenario("crossing", frames=1)
    export_mot_folder(sequence, tmp_path)
    (tmp_path / "crossing" / "stale.txt").write_text("old")
    with pytest.raises(InputError, match="already exists"):
        export_mot_folder(sequence, tmp_path)
    export_mot_folder(sequence, tmp_path, overwrite=True)
    assert not (tmp_path / "crossing" / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crossing"]


def test_an_interrupted_export_leaves_nothing(tmp_path: Path) -> None:
    def interrupt(frame: int) -> None:
        if frame == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        export_mot_folder(load_scenario("crossing", frames=4), tmp_path, on_frame=interrupt)
    assert list(tmp_path.iterdir()) == []


def test_list_and_bad_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "scenarios", "list")
    assert code == 0
    for name in ("demo", "crossing", "crowd", "dance", "approach"):
        assert name in out
    assert "960x540" in out
    code, _, err = run_cli(capsys, "scenarios", "export", "nope", tmp_path)
    assert code == 2 and "unknown scenario 'nope'" in err and len(err.strip().splitlines()) == 1


def test_export_at_another_size_is_the_same_view(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--size 1920x1080 of a 960x540 scenario: twice the focal length, so every box is twice the size
    (the same people, the same view); another aspect ratio or a malformed size is one line."""
    code, _, err = run_cli(
        capsys, "scenarios", "export", "crossing", tmp_path, "--frames", 2, "--size", "1920x1080"
    )
    assert code == 0, err
    folder = tmp_path / "crossing"
    info = read_seqinfo(folder / "seqinfo.ini")
    assert (info.width, info.height) == (1920, 1080)
    big = read_ground_truth(folder / "gt" / "gt.txt")
    small = load_scenario("crossing", frames=2).ground_truth
    np.testing.assert_array_equal(big.ids, small.ids)
    np.testing.assert_allclose(big.boxes, 2 * small.boxes, atol=2.5)
    assert "1600 0 960" in (folder / "camera.txt").read_text()  # fx = 2 x 800, cx = 1920 / 2
    for size, message in (
        ("1000x1000", "is not the aspect ratio of crossing (960x540)"),
        ("big", "WIDTHxHEIGHT"),
    ):
        code, _, err = run_cli(capsys, "scenarios", "export", "crossing", tmp_path / "x", "--size", size)
        assert code == 2 and message in err and err.count("\n") == 1, err
