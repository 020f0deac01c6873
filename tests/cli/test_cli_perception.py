"""`grasp-viewer run` end to end with synthetic and with real (ONNX + offline) perception, and the cache."""

from __future__ import annotations

from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli
from tests.helpers.shared_data import MODELS, MOT15


def flat(text: str) -> str:
    return " ".join(text.split())


def test_demo_second_run_reuses_the_cache(capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    args = ("run", "demo", "--frames", "10", "--record", "off", "--out", tmp_path, "--no-progress")
    code, first, err = run_cli(capsys, *args)
    assert code == 0, err
    assert "perception: detections" in flat(first)
    code, second, err = run_cli(capsys, *args)
    assert code == 0, err
    assert "nothing computed" in flat(second) and "cached: detections 10 frames, depth 10 frames" in flat(
        second
    )
    assert (tmp_path / "demo.txt").is_file()


@pytest.mark.shared("models", "detector", "yolox_nano_416x416.onnx")
@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_real_models_on_tud_stadtmitte(capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The issue's command (YOLOX-nano, box-height depth prior, GrabCut masks, OSNet ReID) on a few frames."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    args = (
        "run",
        MOT15 / "TUD-Stadtmitte",
        "--detector",
        "yolox",
        "--detector-model",
        MODELS / "detector" / "yolox_nano_416x416.onnx",
        "--depth",
        "box-height",
        "--masks",
        "grabcut",
        "--reid",
        "onnx",
        "--reid-model",
        MODELS / "reid" / "osnet_x0_25_msmt17.onnx",
        "--frames",
        "12",
        "--record",
        "light",
        "--out",
        tmp_path,
        "--no-progress",
    )
    code, first, err = run_cli(capsys, *args)
    assert code == 0, err
    assert (tmp_path / "TUD-Stadtmitte.txt").stat().st_size > 0
    stem = "TUD-Stadtmitte__grasptrack__detector-yolox_depth-box-height_masks-grabcut_reid-onnx_frames-12"
    assert len(list(tmp_path.glob(f"{stem}_*.rrd"))) == 1  # the models' paths digested
    assert "TUD-Stadtmitte" in first and "HOTA" in first  # evaluated against the sequence's GT
    code, second, err = run_cli(capsys, *args)
    assert code == 0, err
    assert "nothing computed" in flat(second)
    assert (tmp_path / "TUD-Stadtmitte.txt").read_text() != ""


@pytest.mark.shared("models", "reid", "osnet_x0_25_msmt17.onnx")
@pytest.mark.shared("mot15", "TUD-Campus")
def test_reid_auto_never_drops_appearance_silently(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--reid auto` (the default) on real footage with appearance on: the default ReID model when its
    weights are in the model folders; without them one line naming the choices, exit 2, nothing run. With
    appearance off, or `--reid none`, no model is needed."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # no user model cache either
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path / "no-models"))
    sequence = MOT15 / "TUD-Campus"
    base = (
        "run",
        sequence,
        "--detector",
        "public",
        "--depth",
        "box-height",
        "--masks",
        "box",
        "--frames",
        "3",
    )
    base += ("--no-progress", "--out", tmp_path / "out")
    code, _, err = run_cli(capsys, *base, "--no-record")
    assert code == 2 and err.count("\n") == 1, err
    assert "appearance (on in this tracker config) needs ReID embeddings" in err
    assert "--reid onnx --reid-model PATH" in err and "--no-appearance" in err
    assert not (tmp_path / "out").exists()
    for without in (("--no-appearance",), ("--reid", "none")):
        code, _, err = run_cli(capsys, *base, *without)
        assert code == 0, err
    monkeypatch.setenv("GRASP_MODELS_DIR", str(MODELS))
    code, _, err = run_cli(capsys, *base, "--record", "light")
    assert code == 0, err
    recording = next((tmp_path / "out").glob("*.rrd"))

    perception = open_recording(recording).properties.run["perception"]
    assert perception["reid"]["kind"] == "onnx-reid", perception


@pytest.mark.shared("mot15", "TUD-Campus")
def test_cached_and_uncached_runs_agree_beyond_65_metres(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 25, item 1: at a 5 degree field of view box-height depth is 100-600 m, which the 16-bit
    millimetre cache stored as invalid (74 of 321 detections without a cloud, HOTA 46.925 against 48.868)."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    seq = MOT15 / "TUD-Campus"
    args = (
        *("run", seq, "--detections", seq / "det" / "det_sort_frcnn.txt", "--depth", "box-height"),
        *(
            "--masks",
            "box",
            "--reid",
            "none",
            "--camera",
            "fov",
            "--fov",
            "5",
            "--no-record",
            "--no-progress",
        ),
    )
    outputs = {}
    for name, extra in {"cached": (), "again": (), "uncached": ("--no-cache",)}.items():
        code, out, err = run_cli(capsys, *args, "--out", tmp_path / name, *extra)
        assert code == 0, err
        assert "empty clouds 0 of 321 detections" in flat(out) and "depth valid 100.0 %" in flat(out)
        outputs[name] = (tmp_path / name / "TUD-Campus.txt").read_text()
    assert outputs["cached"] == outputs["again"] == outputs["uncached"]
