"""Evaluating folders as TrackEval lays them out (issue 12): sequences from the ground truth or a seqmap,
TrackEval's tracker folder (results under data/), other files ignored and listed; and the ground-truth
check a run makes before it tracks."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.shared_data import MOT15, REFERENCE
from tracker.errors import InputError
from tracker.io.mot import read_ground_truth, read_seqinfo
from tracker.metrics import check_ground_truth, evaluate_layout, evaluation_layout, read_seqmap

SEQINFO = "[Sequence]\nname={name}\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\n"
GT = "1,1,10,10,20,40,1,1,1\n2,1,11,10,20,40,1,1,1\n3,1,12,10,20,40,1,1,1\n"
RESULTS = "1,5,10,10,20,40,1,-1,-1,-1\n2,5,11,10,20,40,1,-1,-1,-1\n"


def ground_truth(root: Path, *names: str) -> Path:
    for name in names:
        (root / name / "gt").mkdir(parents=True)
        (root / name / "seqinfo.ini").write_text(SEQINFO.format(name=name))
        (root / name / "gt" / "gt.txt").write_text(GT)
    return root


def one_line(error: pytest.ExceptionInfo[InputError]) -> str:
    assert "\n" not in str(error.value)
    return str(error.value)


def test_trackeval_outputs_in_the_results_folder_are_ignored_and_listed(tmp_path: Path) -> None:
    gt = ground_truth(tmp_path / "gt", "MOT17-02", "MOT17-04")
    results = tmp_path / "results"
    results.mkdir()
    (results / "MOT17-02.txt").write_text(RESULTS)
    (results / "pedestrian_summary.txt").write_text("HOTA DetA\n50 50\n")
    (results / "pedestrian_detailed.csv").write_text("seq,HOTA\n")
    (results / ".MOT17-04.txt.123-abcdef12.tmp").write_text("")  # a writer's temporary: not a word
    layout = evaluation_layout(gt, results)
    assert [(s.name, s.results) for s in layout.sequences] == [("MOT17-02", results / "MOT17-02.txt")]
    assert layout.notes() == [
        "ignored, not results of a ground-truth sequence: pedestrian_detailed.csv, pedestrian_summary.txt",
        "not evaluated, no results file: MOT17-04",
    ]
    metrics = evaluate_layout(layout)
    assert list(metrics.per_sequence) == ["MOT17-02"] and metrics.combined["CLR_TP"] == 2


def test_a_trackeval_tracker_folder_is_read_from_its_data_folder(tmp_path: Path) -> None:
    gt = ground_truth(tmp_path / "gt" / "MOT17-train", "MOT17-02")
    tracker = tmp_path / "trackers" / "MOT17-train" / "MyTracker"
    (tracker / "data").mkdir(parents=True)
    (tracker / "data" / "MOT17-02.txt").write_text(RESULTS)
    (tracker / "pedestrian_summary.txt").write_text("")
    (tracker / "pedestrian_plot.pdf").write_text("")
    (tracker / "data" / "notes.md").write_text("")
    layout = evaluation_layout(gt, tracker)
    assert layout.results_folder == tracker / "data"
    assert [s.results for s in layout.sequences] == [tracker / "data" / "MOT17-02.txt"]
    assert layout.ignored == (
        tracker / "data" / "notes.md",
        tracker / "pedestrian_plot.pdf",
        tracker / "pedestrian_summary.txt",
    )


def test_a_seqmap_chooses_the_sequences_and_requires_their_results(tmp_path: Path) -> None:
    gt = ground_truth(tmp_path / "gt", "A", "B", "C")
    results = tmp_path / "results"
    results.mkdir()
    for name in ("A", "B", "C"):
        (results / f"{name}.txt").write_text(RESULTS)
    seqmap = tmp_path / "seqmap.txt"
    seqmap.write_text("name\nC\nA\n\n")
    layout = evaluation_layout(gt, results, seqmap)
    assert [s.name for s in layout.sequences] == ["C", "A"]
    assert layout.ignored == (results / "B.txt",) and layout.without_results == ()
    (results / "A.txt").unlink()
    with pytest.raises(InputError) as error:
        evaluation_layout(gt, results, seqmap)
    assert one_line(error) == f"{seqmap}: sequence 'A' has no results file {results / 'A.txt'}"
    seqmap.write_text("name\nD\n")
    with pytest.raises(InputError) as error:
        evaluation_layout(gt, results, seqmap)
    assert one_line(error) == f"{seqmap}: sequence 'D' has no ground truth {gt / 'D' / 'gt' / 'gt.txt'}"
    seqmap.write_text("name\n../../etc\n")
    with pytest.raises(InputError, match=r"seqmap\.txt:2: sequence name '\.\./\.\./etc' cannot name"):
        read_seqmap(seqmap)


def test_nothing_to_evaluate_is_one_line(tmp_path: Path) -> None:
    gt = ground_truth(tmp_path / "gt", "A")
    results = tmp_path / "results"
    results.mkdir()
    (results / "pedestrian_summary.txt").write_text("")
    with pytest.raises(InputError) as error:
        evaluation_layout(gt, results)
    assert one_line(error) == (
        f"{results}: no results file for any ground-truth sequence (expected <SEQ>.txt for A)"
    )
    with pytest.raises(InputError, match="no ground truth"):
        evaluation_layout(tmp_path / "results", results)


def test_ground_truth_errors_are_found_before_tracking(tmp_path: Path) -> None:
    folder = ground_truth(tmp_path, "MOT17-02") / "MOT17-02"
    info = read_seqinfo(folder / "seqinfo.ini")
    path = folder / "gt" / "gt.txt"
    check_ground_truth(read_ground_truth(path), info)
    cases = {
        GT + "4,1,12,10,20,40,1,1,1\n": ":4: frame 4 is beyond the sequence length 3",
        GT + "3,1,50,10,20,40,1,1,1\n": ":4: gt id 1 appears twice in frame 3",
        GT + "3,2,50,10,20,40,1,14,1\n": ":4: class 14 is not a MOTChallenge class (1..13)",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(InputError) as error:
            check_ground_truth(read_ground_truth(path), info)
        assert one_line(error).startswith(f"{path}{message}")
    check_ground_truth(read_ground_truth(path), info, "MOT15")  # MOT15 reads no classes


@pytest.mark.shared
@pytest.mark.shared("mot15", "TUD-Campus")
@pytest.mark.shared("reference", "ocsort")
def test_the_shared_reference_evaluates_in_a_trackeval_tracker_folder(tmp_path: Path) -> None:
    tracker = tmp_path / "OC_SORT"
    (tracker / "data").mkdir(parents=True)
    (tracker / "data" / "TUD-Campus.txt").write_bytes(
        (REFERENCE / "ocsort" / "frcnn" / "TUD-Campus.txt").read_bytes()
    )
    (tracker / "pedestrian_summary.txt").write_text("")
    layout = evaluation_layout(MOT15, tracker)
    assert layout.without_results == ("TUD-Stadtmitte",)
    metrics = evaluate_layout(layout)
    assert metrics.benchmark.value == "MOT15" and metrics.per_sequence["TUD-Campus"]["CLR_Frames"] == 71
