"""Flags and files that would pass nonsense through (issue 12, case 10), at the command line: every one is
one line naming the flag (or file and line) with exit code 2, before anything is tracked or written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.cli import one_line_error, run_cli
from tests.helpers.shared_data import MODELS
from tracker.config import TrackerConfig
from tracker.io.synthetic import load_scenario
from tracker.io.synthetic.export import export_mot_folder

SEQINFO = "[Sequence]\nname=S\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=640\nimHeight=480\n"
DETECTIONS = "1,-1,10,20,30,60,0.9\n2,-1,12,20,30,60,0.9\n3,-1,14,20,30,60,0.9\n"
FOV_RULE = "a horizontal field of view must lie between 1 and 179 degrees, ends excluded"
GT = "1,1,10,20,30,60,1,1,1\n2,1,12,20,30,60,1,1,1\n3,1,14,20,30,60,1,1,1\n"


@pytest.fixture
def out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "out"


def run_demo(capsys: pytest.CaptureFixture[str], out: Path, *flags: str) -> tuple[int, str, str]:
    return run_cli(capsys, "run", "demo", "--frames", "2", "--out", out, "--no-progress", *flags)


NONSENSE = {
    ("--voxel-size", "nan"): "tracker settings: voxel_size must be finite, got nan",
    ("--voxel-size", "inf"): "tracker settings: voxel_size must be finite, got inf",
    ("--voxel-size", "1e-300"): "tracker settings: voxel_size must be between 0.0001 and 10000, got 1e-300",
    ("--voxel-size", "1e300"): "tracker settings: voxel_size must be between 0.0001 and 10000, got 1e+300",
    ("--voxel-footprint-px", "0"): "tracker settings: voxel_footprint_px must be between 0.1 and 1000, got 0",
    ("--set", "voxel_size=nan"): "tracker settings: voxel_size must be finite, got nan",
    ("--occlusion-alpha", "nan"): "tracker settings: occlusion_alpha must be finite, got nan",
    ("--detector-min-score", "nan"): "--detector-min-score nan: a score threshold must be a finite number",
    ("--fov", "nan"): f"--fov nan: {FOV_RULE}",
    ("--fov", "180"): f"--fov 180: {FOV_RULE}",
    # Issue 25, item 12: the flag had allowed (0, 180) and the camera then refused 0.5 in other words.
    ("--fov", "0.5"): f"--fov 0.5: {FOV_RULE}",
    ("--fov", "179.5"): f"--fov 179.5: {FOV_RULE}",
    ("--person-height", "0"): "--person-height 0: a height must be a positive finite number of metres",
    ("--intrinsics", "500,500,nan,240"): (
        "--intrinsics '500,500,nan,240': focal lengths must be positive and every value finite"
    ),
    ("--seed", "-1"): "--seed -1: a seed is a whole number of 0 or more",
}


@pytest.mark.parametrize(("flags", "message"), NONSENSE.items())
def test_numbers_that_mean_nothing(capsys, out: Path, flags: tuple[str, str], message: str) -> None:
    code, printed, err = run_demo(capsys, out, *flags)
    assert one_line_error(code, err) == message
    assert printed == "" and not out.exists()


def test_a_word_where_a_number_goes_is_one_line_for_every_tracker_flag(capsys, out: Path) -> None:
    """Typer would draw a box of several lines around it; every generated flag that takes a number is
    checked, not a sample."""
    from grasp_viewer.run.config_fields import config_fields

    numbers = [f for f in config_fields() if f.has_flag and f.kind in (int, float)]
    assert len(numbers) > 10
    for target in numbers:
        code, _, err = run_demo(capsys, out, target.flag, "many")
        kind = target.kind.__name__
        assert one_line_error(code, err) == f"{target.flag} 'many': 'many' is not a valid {kind}"
    code, _, err = run_demo(capsys, out, "--max-age", "1.5")
    assert one_line_error(code, err) == "--max-age '1.5': '1.5' is not a valid int"
    assert not out.exists()


def test_every_number_field_refuses_nan_and_infinity() -> None:
    """The config itself, which every flag and --set go through."""
    floats = [name for name, value in TrackerConfig().to_dict().items() if type(value) is float]
    for name in floats:
        for bad in (float("nan"), float("inf")):
            with pytest.raises(ValueError, match=f"{name} must be finite"):
                TrackerConfig().replace(**{name: bad})


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--frames", "0"], "Invalid value for '--frames'"),
        (["--no-such-flag"], "No such option: --no-such-flag"),
    ],
)
def test_the_parsers_own_errors_are_one_line(capsys, out: Path, flags: list[str], message: str) -> None:
    code, _, err = run_demo(capsys, out, *flags)
    line = one_line_error(code, err)
    assert line.startswith(message) and line.endswith("(see `grasp-viewer run --help`)")


def mot_folder(root: Path, gt: str, results: str | None = None) -> Path:
    (root / "S" / "det").mkdir(parents=True)
    (root / "S" / "gt").mkdir()
    (root / "S" / "seqinfo.ini").write_text(SEQINFO)
    (root / "S" / "det" / "det.txt").write_text(DETECTIONS)
    (root / "S" / "gt" / "gt.txt").write_text(gt)
    return root / "S"


def run_public(capsys, folder: Path, out: Path) -> tuple[int, str, str]:
    return run_cli(
        capsys, "run", folder, "--preset", "ocsort", "--detector", "public", "--no-record", "--out", out,
        "--no-progress",
    )  # fmt: skip


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("2,1e20,12,20,30,60,1,1,1", "gt.txt:2: id 1e+20 is beyond ±2147483647"),
        ("9,1,12,20,30,60,1,1,1", "gt.txt:2: frame 9 is beyond the sequence length 3"),
        ("1,1,12,20,30,60,1,1,1", "gt.txt:2: gt id 1 appears twice in frame 1"),
        ("2,1,12,20,30,60,1,14,1", "gt.txt:2: class 14"),
    ],
)
def test_ground_truth_errors_stop_the_run_before_it_tracks(
    capsys, tmp_path: Path, out: Path, row: str, message: str
) -> None:
    lines = GT.splitlines()
    folder = mot_folder(tmp_path, "\n".join([lines[0], row, lines[2]]) + "\n")
    code, printed, err = run_public(capsys, folder, out)
    assert message in one_line_error(code, err)
    assert printed == "" and not out.exists()  # before: tracked, results written, then refused


def test_ids_of_1e20_in_results_are_one_line_in_eval(capsys, tmp_path: Path) -> None:
    folder = mot_folder(tmp_path / "gt", GT)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "S.txt").write_text("1,1e20,10,20,30,60,1,-1,-1,-1\n")
    code, _, err = run_cli(capsys, "eval", "--gt", folder.parent, "--results", tmp_path / "results")
    assert (
        one_line_error(code, err)
        == f"{tmp_path / 'results' / 'S.txt'}:1: track id 1e+20 is beyond ±2147483647"
    )


@pytest.mark.shared("models", "detector", "yolox_nano_416x416.onnx")
def test_a_detector_passed_as_the_reid_model_is_refused_by_its_output(
    capsys, tmp_path: Path, out: Path
) -> None:
    sequence = export_mot_folder(load_scenario("crossing", frames=2), tmp_path)
    detector = MODELS / "detector" / "yolox_nano_416x416.onnx"
    code, printed, err = run_cli(
        capsys, "run", sequence, "--detector", "public", "--depth", "precomputed", "--depth-dir",
        sequence / "depth", "--masks", "box", "--reid", "onnx", "--reid-model", detector, "--out", out,
        "--no-progress",
    )  # fmt: skip
    assert one_line_error(code, err) == (
        f"{detector}: ReID output shape [1, 3549, 85]; expected one embedding per crop, [batch, D] "
        "(is this a ReID model?)"
    )
    assert printed == ""
