"""MOTChallenge readers and writers: column variants, validation with file:line messages, atomic writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.helpers.shared_data import MOT15
from tracker.errors import InputWarning
from tracker.io.mot import (
    MotFormatError,
    format_results,
    read_detections,
    read_ground_truth,
    read_results,
    read_seqinfo,
    write_atomic,
)


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_detection_column_variants(tmp_path: Path) -> None:
    ten = write(tmp_path, "ten.txt", "1,-1,10,20,30,40,0.9,-1,-1,-1\n2,-1,0,0,5,5,0.5,-1,-1,-1\n")
    seven = write(tmp_path, "seven.txt", "1,-1,10,20,30,40,0.9\n")
    np.testing.assert_array_equal(read_detections(ten).frame(1), [[10, 20, 40, 60, 0.9]])
    np.testing.assert_array_equal(read_detections(ten).frame(2), [[0, 0, 5, 5, 0.5]])
    np.testing.assert_array_equal(read_detections(seven).frame(1), [[10, 20, 40, 60, 0.9]])
    assert read_detections(ten).frame(7).shape == (0, 5)


@pytest.mark.parametrize(
    "line",
    [
        "1,-1,10,20,30,40,0.9,-1,-1,-1,7",  # 11 columns, where 6 were refused
        "1,3,10,20,30",  # frame, id, x, y, w that lost h: had been read as frame, x, y, w, h
        "1,10,20,30,40",  # frame, x, y, w, h is the same count: ambiguous, so neither is read
        "1,-1,10,20,30,40,0.9,1",
    ],
)
def test_only_seven_or_ten_detection_columns_are_read(tmp_path: Path, line: str) -> None:
    """Issue 25, item 11: one rule for every column count, said in one line."""
    path = write(tmp_path, "det.txt", f"{line}\n")
    columns = len(line.split(","))
    with pytest.raises(MotFormatError, match=rf"det.txt:1: detection line has {columns} columns; expected 7"):
        read_detections(path)


def test_repeated_detection_rows_and_an_empty_file_are_said(tmp_path: Path) -> None:
    """Issue 25, item 11: each repeated row becomes a second detection of the same person (TUD-Campus's
    detections twice: HOTA 49.9 -> 33.2), and an empty file tracks nothing; both were silent."""
    rows = "1,-1,10,20,30,40,0.9\n1,-1,50,20,30,40,0.8\n1,-1,10,20,30,40,0.9\n2,-1,50,20,30,40,0.8\n"
    path = write(tmp_path, "det.txt", rows + "1,-1,50,20,30,40,0.8\n")
    with pytest.warns(InputWarning) as caught:
        detections = read_detections(path)
    assert [str(w.message) for w in caught] == [
        f"{path}:3: repeats line 1 exactly (2 repeated rows in the file); each is tracked as a detection of "
        "its own"
    ]
    assert detections.frame(1).shape == (4, 5)  # kept: the file says what was detected
    empty = write(tmp_path, "empty.txt", "\n\n")
    with pytest.warns(InputWarning, match=r"empty.txt: no detections at all; every frame is tracked empty"):
        assert read_detections(empty).count == 0


@pytest.mark.parametrize("box", ["10,20,-30,40", "10,20,30,0"])
def test_ground_truth_and_results_boxes_need_a_positive_size(tmp_path: Path, box: str) -> None:
    """Issue 25, item 11: a GT box of negative width was read while the same detection was refused."""
    w, h = box.split(",")[2:]
    for reader, line in (
        (read_ground_truth, f"1,3,{box},1,-1,-1,-1"),
        (read_results, f"1,3,{box},1,-1,-1,-1"),
    ):
        path = write(tmp_path, "rows.txt", f"1,4,5,5,10,10,1,-1,-1,-1\n{line}\n")
        with pytest.raises(
            MotFormatError, match=rf"rows.txt:2: box width {w} and height {h} must be positive"
        ):
            reader(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,-1,10,20,30,40,0.9\n1,-1,10,abc,30,40,0.9\n", ":2: 'abc' is not a number"),
        ("1,-1,10,20\n", ":1: detection line has 4 columns"),
        ("1,-1,10,20,-30,40,0.9\n", ":1: box width -30 and height 40 must be positive"),
        ("1.5,-1,10,20,30,40,0.9\n", ":1: frame 1.5 must be a positive integer"),
        ("1,-1,10,20,30,40,nan\n", ":1: score is NaN or infinite"),
        ("1,-1,10,inf,30,40,0.9\n", ":1: detection line has NaN or infinite values"),
        ("1,-1,10,20,30,40\n", ":1: detection line has 6 columns"),
    ],
)
def test_malformed_detections_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, "det.txt", text)
    with pytest.raises(MotFormatError) as error:
        read_detections(path)
    assert str(error.value).startswith(str(path)) and message in str(error.value)
    assert "\n" not in str(error.value)


def test_ground_truth_mot15_and_mot17_columns(tmp_path: Path) -> None:
    mot15 = read_ground_truth(write(tmp_path, "a.txt", "1,3,10,20,30,40,1,-1,-1,-1\n"))
    mot17 = read_ground_truth(write(tmp_path, "b.txt", "1,3,10,20,30,40,0,7,0.25\n"))
    assert mot15.ids.tolist() == [3] and mot15.consider.tolist() == [1.0] and mot15.classes.tolist() == [-1.0]
    assert mot17.consider.tolist() == [0.0] and mot17.classes.tolist() == [7.0]
    assert mot17.visibility.tolist() == [0.25]
    with pytest.raises(MotFormatError, match=r"b2.txt:1: id 3.5 is not an integer"):
        read_ground_truth(write(tmp_path, "b2.txt", "1,3.5,10,20,30,40,1,1,1\n"))


def test_results_round_trip(tmp_path: Path) -> None:
    text = format_results(
        [(1, 2, np.array([10.0, 20.0, 40.0, 80.0])), (2, 2, np.array([11.5, 20.0, 41.5, 80.0]))]
    )
    assert text.splitlines()[0] == "1,2,10.000000,20.000000,30.000000,60.000000,1,-1,-1,-1"
    path = tmp_path / "out" / "seq.txt"
    write_atomic(path, text)
    results = read_results(path)
    assert results.frames.tolist() == [1, 2] and results.ids.tolist() == [2, 2]
    np.testing.assert_allclose(results.boxes[1], [11.5, 20.0, 30.0, 60.0])
    assert not list(path.parent.glob(".*.tmp"))


def test_results_with_non_integer_id(tmp_path: Path) -> None:
    with pytest.raises(MotFormatError, match=r"r.txt:2: track id 1.5 is not an integer"):
        read_results(write(tmp_path, "r.txt", "1,1,0,0,1,1,1,-1,-1,-1\n1,1.5,0,0,1,1,1,-1,-1,-1\n"))


def test_seqinfo(tmp_path: Path) -> None:
    ok = write(
        tmp_path,
        "seqinfo.ini",
        "[Sequence]\nname=S\nimDir=img1\nframeRate=30\nseqLength=5\nimWidth=64\nimHeight=48\nimExt=.png\n",
    )
    info = read_seqinfo(ok)
    assert (info.name, info.length, info.width, info.height, info.frame_rate, info.image_ext) == (
        "S",
        5,
        64,
        48,
        30.0,
        ".png",
    )
    bad = write(
        tmp_path, "bad.ini", "[Sequence]\nname=S\nseqLength=x\nimWidth=64\nimHeight=48\nframeRate=30\n"
    )
    with pytest.raises(MotFormatError, match="seqLength='x' is not a number"):
        read_seqinfo(bad)
    with pytest.raises(MotFormatError, match="no \\[Sequence\\] section"):
        read_seqinfo(write(tmp_path, "empty.ini", "[Other]\n"))


@pytest.mark.shared("mot15", "TUD-Campus")
def test_reads_the_shared_mot15_files() -> None:
    dets = read_detections(MOT15 / "TUD-Campus" / "det" / "det.txt")
    gt = read_ground_truth(MOT15 / "TUD-Campus" / "gt" / "gt.txt")
    assert dets.last_frame == 71 and len(gt) == 359 and len(set(gt.ids.tolist())) == 8
    # ACF detections carry scores outside [0, 1]; they are read as they are.
    assert dets.frame(1)[:, 4].max() > 1.0


@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_mot15_world_coordinates_are_not_classes() -> None:
    """TUD-Stadtmitte's gt has world coordinates in columns 8-10: still MOT15, not a bad class column."""
    from tracker.metrics import infer_benchmark

    gt = read_ground_truth(MOT15 / "TUD-Stadtmitte" / "gt" / "gt.txt")
    assert gt.columns == 10 and infer_benchmark("TUD-Stadtmitte", gt).value == "MOT15"
