"""Bad input to `grasp-viewer run`: one line naming the file or frame, exit code 2, nothing half-written.

The sequence is a short synthetic scenario exported as a MOTChallenge folder (images, det.txt, depth
PNGs, mask PNGs), then broken in one way per test.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.cli import run_cli
from tests.helpers.shared_data import MODELS

FRAMES = 4


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from grasp_viewer.cli import main

    root = tmp_path_factory.mktemp("export")
    try:
        main(["scenarios", "export", "crossing", str(root), "--frames", str(FRAMES), "--no-progress"])
    except SystemExit as exit_:
        assert exit_.code in (0, None)
    return root / "crossing"


@pytest.fixture
def sequence(exported: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private copy of the exported sequence to break."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    copy = tmp_path / "crossing"
    shutil.copytree(exported, copy)
    return copy


def run_real(capsys, sequence: Path, *flags: str, depth_dir: Path | None = None) -> tuple[int, str, str]:
    """grasptrack on the exported folder with its own detections, depth (or depth_dir) and box masks."""
    return run_cli(
        capsys, "run", sequence, "--detector", "public", "--depth", "precomputed", "--depth-dir",
        depth_dir or sequence / "depth", "--masks", "box", "--reid", "none", "--no-appearance", "--out",
        sequence.parent / "out", "--no-progress", *flags,
    )  # fmt: skip


def assert_one_line(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = [line for line in err.splitlines() if not line.startswith("grasp-viewer: warning")]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], err


def test_the_exported_sequence_runs(capsys, sequence: Path) -> None:
    code, _, err = run_real(capsys, sequence)
    assert code == 0, err
    assert (sequence.parent / "out" / "crossing.txt").is_file()


def test_missing_image_folder(capsys, sequence: Path) -> None:
    shutil.rmtree(sequence / "img1")
    code, _, err = run_real(capsys, sequence)
    assert_one_line(code, err, "image folder img1/ is missing")
    assert not (sequence.parent / "out" / "crossing.txt").exists()


def test_image_of_another_size(capsys, sequence: Path) -> None:
    cv2.imwrite(str(sequence / "img1" / "000002.jpg"), np.zeros((100, 120, 3), np.uint8))
    code, _, err = run_real(capsys, sequence)
    assert_one_line(code, err, "000002.jpg", "120x100", "seqinfo.ini says 960x540")


def test_unreadable_image(capsys, sequence: Path) -> None:
    (sequence / "img1" / "000003.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    code, _, err = run_real(capsys, sequence)
    assert_one_line(code, err, "000003.jpg", "cannot decode")


def test_depth_map_of_the_wrong_size(capsys, sequence: Path) -> None:
    cv2.imwrite(str(sequence / "depth" / "000002.png"), np.full((54, 96), 5000, np.uint16))
    code, _, err = run_real(capsys, sequence)
    assert_one_line(code, err, "000002.png")


def test_nan_and_infinite_depth_is_masked_counted_and_warned(capsys, sequence: Path) -> None:
    depth_npy = sequence / "depth_npy"
    depth_npy.mkdir()
    for frame in range(1, FRAMES + 1):
        png = cv2.imread(str(sequence / "depth" / f"{frame:06d}.png"), cv2.IMREAD_UNCHANGED)
        depth = png.astype(np.float32) / 1000.0
        depth[depth == 0] = np.nan
        depth[:5, :5] = np.inf
        np.save(depth_npy / f"{frame:06d}.npy", depth)
    code, _, err = run_real(capsys, sequence, depth_dir=depth_npy)
    assert code == 0, err
    warned = [line for line in err.splitlines() if "NaN or infinite depth pixels" in line]
    assert len(warned) == 1 and "masked out" in warned[0]


def test_weights_path_that_does_not_exist(capsys, sequence: Path) -> None:
    code, _, err = run_cli(
        capsys,
        "run",
        sequence,
        "--detector",
        "yolox",
        "--detector-model",
        sequence / "nope.onnx",
        "--preset",
        "ocsort",
        "--no-record",
        "--no-progress",
    )
    assert_one_line(code, err, "nope.onnx")


@pytest.mark.shared("models", "detector", "yolox_nano_416x416.onnx")
def test_onnx_model_with_an_unexpected_input_shape(capsys, sequence: Path) -> None:
    """The ReID model where the detector belongs: a model of the wrong kind is refused by its input."""
    code, _, err = run_cli(
        capsys,
        "run",
        sequence,
        "--detector",
        "yolox",
        "--detector-model",
        MODELS / "reid" / "osnet_x0_25_msmt17.onnx",
        "--preset",
        "ocsort",
        "--no-record",
        "--no-progress",
    )
    assert_one_line(code, err, "osnet_x0_25_msmt17.onnx")


def test_detections_with_nan(capsys, sequence: Path) -> None:
    det = sequence / "det" / "det.txt"
    lines = det.read_text().splitlines()
    lines[2] = ",".join(["nan" if i == 4 else v for i, v in enumerate(lines[2].split(","))])
    det.write_text("\n".join(lines) + "\n")
    code, _, err = run_real(capsys, sequence)
    assert_one_line(code, err, "det.txt:3")
