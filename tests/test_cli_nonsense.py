"""Files that would pass nonsense through (issue 12, case 10), at the command line: one line naming the
file and line with exit code 2, before anything is tracked or written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.cli import run_cli

SEQINFO = "[Sequence]\nname=S\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=640\nimHeight=480\n"
DETECTIONS = "1,-1,10,20,30,60,0.9\n2,-1,12,20,30,60,0.9\n3,-1,14,20,30,60,0.9\n"
GT = "1,1,10,20,30,60,1,1,1\n2,1,12,20,30,60,1,1,1\n3,1,14,20,30,60,1,1,1\n"


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    (line,) = err.splitlines()
    assert line.startswith("grasp-viewer: error: "), line
    return line.removeprefix("grasp-viewer: error: ")


@pytest.fixture
def out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "out"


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
