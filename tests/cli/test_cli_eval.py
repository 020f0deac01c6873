"""`grasp-viewer eval` through grasp_viewer.cli.main: the reference run, the JSON, and bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from grasp_viewer.cli import main
from tests.helpers.shared_data import MOT15, REFERENCE

SEQINFO = "[Sequence]\nname={name}\nframeRate=25\nseqLength={length}\nimWidth=640\nimHeight=480\n"
GOOD_RESULTS = "1,7,0,0,10,10,1,-1,-1,-1\n2,7,0,0,10,10,1,-1,-1,-1\n3,8,0,0,10,10,1,-1,-1,-1\n"


def run(args: list[str]) -> int:
    with pytest.raises(SystemExit) as exited:
        main(["eval", *args])
    return exited.value.code


def make_gt_root(root: Path, sequences: dict[str, str], length: int = 3) -> Path:
    for name, gt_text in sequences.items():
        (root / name / "gt").mkdir(parents=True)
        (root / name / "seqinfo.ini").write_text(SEQINFO.format(name=name, length=length))
        (root / name / "gt" / "gt.txt").write_text(gt_text)
    return root


@pytest.fixture
def small(tmp_path: Path) -> tuple[Path, Path]:
    """A GT root with two 3-frame MOT15-style sequences and a results folder with both files."""
    gt_text = "".join(f"{f},1,0,0,10,10,1,-1,-1,-1\n" for f in (1, 2, 3))
    gt_root = make_gt_root(tmp_path / "gt", {"SEQ-A": gt_text, "SEQ-B": gt_text})
    results = tmp_path / "results"
    results.mkdir()
    (results / "SEQ-A.txt").write_text(GOOD_RESULTS)
    (results / "SEQ-B.txt").write_text("".join(f"{f},3,0,0,10,10,1,-1,-1,-1\n" for f in (1, 2, 3)))
    return gt_root, results


@pytest.mark.shared("mot15", "TUD-Campus")
@pytest.mark.shared("reference", "trackeval", "frcnn", "TUD-Campus.json")
def test_reference_run_prints_and_writes_trackeval_values(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    results.mkdir()
    shutil.copy(REFERENCE / "ocsort" / "frcnn" / "TUD-Campus.txt", results / "TUD-Campus.txt")
    out = tmp_path / "out" / "metrics.json"
    assert run(["--gt", str(MOT15), "--results", str(results), "--json", str(out)]) == 0
    captured = capsys.readouterr()
    row = next(line for line in captured.out.splitlines() if "TUD-Campus" in line and "49.889" in line)
    for shown in ("49.889", "47.885", "52.085", "58.774", "69.243"):
        assert shown in row
    assert row.rstrip(" │|").split()[-1] == "3"  # IDSW
    assert "COMBINED_SEQ" in captured.out
    # The GT root also holds TUD-Stadtmitte, which has no results file: named, not evaluated.
    assert "TUD-Stadtmitte" in captured.err
    written = json.loads(out.read_text())
    assert set(written) == {"TUD-Campus", "COMBINED_SEQ"}
    expected = json.loads((REFERENCE / "trackeval" / "frcnn" / "TUD-Campus.json").read_text())["metrics"]
    for key in written:
        for name, value in expected.items():
            assert written[key][name] == pytest.approx(value, abs=1e-9, rel=0), (key, name)


def test_json_has_every_sequence_and_the_combination(small: tuple[Path, Path], tmp_path: Path) -> None:
    gt_root, results = small
    out = tmp_path / "metrics.json"
    assert (
        run(["--gt", str(gt_root), "--results", str(results), "--json", str(out), "--benchmark", "MOT15"])
        == 0
    )
    written = json.loads(out.read_text())
    assert list(written) == ["SEQ-A", "SEQ-B", "COMBINED_SEQ"]
    # SEQ-A: one switch (7 -> 8 in frame 3); SEQ-B: perfect. Combined from counts: TP 6, IDSW 1.
    assert (written["SEQ-A"]["IDSW"], written["SEQ-B"]["IDSW"], written["COMBINED_SEQ"]["IDSW"]) == (1, 0, 1)
    assert written["COMBINED_SEQ"]["CLR_TP"] == 6
    assert written["COMBINED_SEQ"]["MOTA"] == pytest.approx(5 / 6, abs=1e-15)
    assert not list(tmp_path.glob(".metrics.json.*"))  # no temporary left behind


def test_help_names_every_default(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["--help"]) == 0
    # Undo rich's panel layout: drop the borders and join the wrapped lines.
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())
    for flag in ("--gt", "--results", "--benchmark", "--json"):
        assert flag in text
    assert "Default: inferred" in text
    assert "Default: no JSON" in text


def assert_one_line_error(capsys: pytest.CaptureFixture[str], *fragments: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for fragment in fragments:
        assert fragment in err[0]


@pytest.mark.parametrize(
    ("content", "fragments"),
    [
        ("1,7,0,0,10,10,1,-1,-1,-1\n1,8,zero,0,10,10\n", ("SEQ-A.txt:2:", "'zero' is not a number")),
        ("1,7,0,0,10,10,1,-1,-1,-1\n\n2,7.5,0,0,10,10,1,-1,-1,-1\n", ("SEQ-A.txt:3:", "not an integer")),
        ("1,7,0,0,10\n", ("SEQ-A.txt:1:", "columns")),
        (
            "1,7,0,0,10,10,1,-1,-1,-1\n9,7,0,0,10,10,1,-1,-1,-1\n",
            ("SEQ-A.txt:2:", "beyond the sequence length 3"),
        ),
        (
            "1,7,0,0,10,10,1,-1,-1,-1\n1,7,5,0,10,10,1,-1,-1,-1\n",
            ("SEQ-A.txt:2:", "track id 7 appears twice"),
        ),
        ("1,7,0,0,10,10,1,2,-1,-1\n", ("SEQ-A.txt:1:", "column 8 is 2")),
    ],
)
def test_bad_results_file_is_one_line_and_writes_nothing(
    small: tuple[Path, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    content: str,
    fragments: tuple[str, ...],
) -> None:
    gt_root, results = small
    (results / "SEQ-A.txt").write_text(content)
    out = tmp_path / "metrics.json"
    assert run(["--gt", str(gt_root), "--results", str(results), "--json", str(out)]) == 2
    assert_one_line_error(capsys, *fragments)
    assert not out.exists()


def test_trackeval_outputs_and_stray_files_are_ignored_and_named(
    small: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's case: TrackEval writes pedestrian_summary.txt and pedestrian_detailed.csv into the
    results folder; eval used to refuse it ("unknown sequence")."""
    gt_root, results = small
    (results / "pedestrian_summary.txt").write_text("HOTA DetA AssA\n50 50 50\n")
    (results / "pedestrian_detailed.csv").write_text("seq,HOTA\n")
    (results / "SEQ-Z.txt").write_text(GOOD_RESULTS)  # no ground truth: not a results file of ours
    out = tmp_path / "metrics.json"
    assert run(["--gt", str(gt_root), "--results", str(results), "--json", str(out)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "note: ignored, not results of a ground-truth sequence: SEQ-Z.txt, pedestrian_detailed.csv, "
        "pedestrian_summary.txt"
    ]
    assert list(json.loads(out.read_text())) == ["SEQ-A", "SEQ-B", "COMBINED_SEQ"]


def test_a_trackeval_tracker_folder_is_read_from_its_data(
    small: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt_root, results = small
    tracker = tmp_path / "trackers" / "MOT15-train" / "MyTracker"
    tracker.mkdir(parents=True)
    results.rename(tracker / "data")
    (tracker / "pedestrian_summary.txt").write_text("")
    out = tmp_path / "metrics.json"
    assert run(["--gt", str(gt_root), "--results", str(tracker), "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "MOT15 rules" in captured.out
    assert captured.err.splitlines() == [
        "note: ignored, not results of a ground-truth sequence: pedestrian_summary.txt"
    ]
    assert list(json.loads(out.read_text())) == ["SEQ-A", "SEQ-B", "COMBINED_SEQ"]


def test_a_seqmap_chooses_the_sequences_and_their_order(
    small: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt_root, results = small
    seqmap = tmp_path / "MOT15-train.txt"
    seqmap.write_text("name\nSEQ-B\n")
    out = tmp_path / "metrics.json"
    assert (
        run(["--gt", str(gt_root), "--results", str(results), "--seqmap", str(seqmap), "--json", str(out)])
        == 0
    )
    assert list(json.loads(out.read_text())) == ["SEQ-B", "COMBINED_SEQ"]
    assert capsys.readouterr().err.splitlines() == [
        "note: ignored, not results of a ground-truth sequence: SEQ-A.txt"
    ]
    seqmap.write_text("name\nSEQ-B\nSEQ-C\n")
    assert run(["--gt", str(gt_root), "--results", str(results), "--seqmap", str(seqmap)]) == 2
    assert_one_line_error(capsys, f"{seqmap}: sequence 'SEQ-C' has no ground truth")


def test_a_json_path_that_cannot_be_written_is_refused_first(
    small: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt_root, results = small
    (tmp_path / "dir").mkdir()
    assert run(["--gt", str(gt_root), "--results", str(results), "--json", str(tmp_path / "dir")]) == 2
    assert_one_line_error(capsys, f"{tmp_path / 'dir'}: is a folder")
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("missing", ["gt", "results"])
def test_missing_folders(small: tuple[Path, Path], capsys: pytest.CaptureFixture[str], missing: str) -> None:
    gt_root, results = small
    args = {"gt": gt_root, "results": results}
    args[missing] = args[missing].parent / "nowhere"
    assert run(["--gt", str(args["gt"]), "--results", str(args["results"])]) == 2
    assert_one_line_error(capsys, "nowhere", "not a folder")


def test_empty_results_folder(small: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    gt_root, results = small
    for path in results.iterdir():
        path.unlink()
    assert run(["--gt", str(gt_root), "--results", str(results)]) == 2
    assert_one_line_error(capsys, "no results file for any ground-truth sequence", "SEQ-A, SEQ-B")


def test_sequences_of_different_benchmarks_need_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt_root = make_gt_root(
        tmp_path / "gt",
        {"MOT17-02": "1,1,0,0,10,10,1,1,1.0\n", "TUD-Campus": "1,1,0,0,10,10,1,-1,-1,-1\n"},
    )
    results = tmp_path / "results"
    results.mkdir()
    for name in ("MOT17-02", "TUD-Campus"):
        (results / f"{name}.txt").write_text("1,7,0,0,10,10,1,-1,-1,-1\n")
    assert run(["--gt", str(gt_root), "--results", str(results)]) == 2
    assert_one_line_error(capsys, "MOT17-02: MOT17", "TUD-Campus: MOT15", "--benchmark")
    assert run(["--gt", str(gt_root), "--results", str(results), "--benchmark", "MOT15"]) == 0
