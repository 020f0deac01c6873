"""Hostile MOTChallenge input (issue 12): names that escape folders, huge boxes and ids, encodings,
non-finite numbers, truncated JPEGs, duplicate names in a split, detections beyond the sequence.
Each is refused in one line naming the file (and line or frame), or used and said once."""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from tracker.errors import InputError, InputWarning
from tracker.io.mot import (
    MotFormatError,
    format_results,
    read_detections,
    read_ground_truth,
    read_results,
    read_seqinfo,
)
from tracker.io.mot_sequence import MotSequence, open_split
from tracker.io.sequence import FrameContext
from tracker.io.sources import open_sequences
from tracker.perception.detection_file import DetectionFileDetector
from tracker.perception.pipeline import Perception

SEQINFO = (
    "[Sequence]\nname={name}\nimDir=img1\nframeRate={rate}\nseqLength={length}\nimWidth=64\nimHeight=48\n"
)
HUGE_BOX_ROW = "2,-1,100,100,1e160,1e160,42.8,-1,-1,-1\n"


def one_line(error: pytest.ExceptionInfo[BaseException]) -> str:
    message = str(error.value)
    assert "\n" not in message and isinstance(error.value, InputError)
    return message


def make_sequence(folder: Path, name: str = "S", length: int = 3, rate: str = "25") -> Path:
    (folder / "img1").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name=name, rate=rate, length=length))
    for frame in range(1, length + 1):
        image = np.full((48, 64, 3), 40 * frame, np.uint8)
        cv2.imwrite(str(folder / "img1" / f"{frame:06d}.jpg"), image)
    return folder


@pytest.mark.parametrize(
    ("name", "problem"),
    [
        ("../../ESCAPED", "it holds a path separator"),
        ("/tmp/absolute", "it holds a path separator"),
        ("a/b", "it holds a path separator"),
        ("..", "it names a folder"),
        (".hidden", "it starts with a dot (hidden files)"),
        ("x" * 200, "it is longer than 128 bytes"),
    ],
)
def test_a_sequence_name_that_is_not_a_plain_file_name_is_refused(
    tmp_path: Path, name: str, problem: str
) -> None:
    folder = make_sequence(tmp_path / "seq", name=name)
    with pytest.raises(InputError) as error:
        open_sequences(str(folder))
    assert one_line(error) == (
        f"{folder / 'seqinfo.ini'}: sequence name {name!r} cannot name output files: {problem}"
    )


def test_an_empty_name_is_refused_and_a_missing_one_is_the_folders(tmp_path: Path) -> None:
    path = tmp_path / "TUD-Campus" / "seqinfo.ini"
    path.parent.mkdir()
    path.write_text("[Sequence]\nname=\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\n")
    with pytest.raises(InputError, match="it is empty"):
        read_seqinfo(path)
    path.write_text("[Sequence]\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\n")
    assert read_seqinfo(path).name == "TUD-Campus"


def test_a_percent_sign_in_seqinfo_is_a_character(tmp_path: Path) -> None:
    path = tmp_path / "seqinfo.ini"
    path.write_text(SEQINFO.format(name="100%-crowd", rate="25", length=3))
    assert read_seqinfo(path).name == "100%-crowd"


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("frameRate", "nan", "frameRate='nan' must be a positive finite number"),
        ("frameRate", "inf", "frameRate='inf' must be a positive finite number"),
        ("seqLength", "1e20", "seqLength='1e20' is not a number"),
        ("seqLength", "99999999999", "seqLength='99999999999' is beyond 1000000"),
        ("seqLength", "2000000000", "seqLength='2000000000' is beyond 1000000"),  # issue 25, item 10
        ("imWidth", "100000", "imWidth='100000' is beyond 65535"),
    ],
)
def test_nonsense_numbers_in_seqinfo_are_refused(tmp_path: Path, key: str, value: str, message: str) -> None:
    path = tmp_path / "seqinfo.ini"
    lines = SEQINFO.format(name="S", rate="25", length=3).splitlines()
    path.write_text("\n".join(f"{key}={value}" if line.startswith(f"{key}=") else line for line in lines))
    with pytest.raises(MotFormatError) as error:
        read_seqinfo(path)
    assert one_line(error) == f"{path}: {message}"


def test_a_byte_order_mark_is_accepted_and_non_utf8_refused_naming_the_line(tmp_path: Path) -> None:
    seqinfo = tmp_path / "seqinfo.ini"
    seqinfo.write_bytes(b"\xef\xbb\xbf" + SEQINFO.format(name="S", rate="25", length=3).encode())
    assert read_seqinfo(seqinfo).name == "S"
    det = tmp_path / "det.txt"
    det.write_bytes(b"\xef\xbb\xbf1,-1,10,20,30,40,0.9,-1,-1,-1\n")
    np.testing.assert_array_equal(read_detections(det).frame(1), [[10, 20, 40, 60, 0.9]])
    seqinfo.write_bytes(SEQINFO.format(name="Caf\xe9", rate="25", length=3).encode("latin-1"))
    with pytest.raises(MotFormatError) as error:
        read_seqinfo(seqinfo)
    assert one_line(error) == f"{seqinfo}:2: seqinfo.ini is not UTF-8 text (byte 0xe9 at offset 19)"
    det.write_bytes(b"1,-1,10,20,30,40,0.9\n2,-1,10,20,30,40,0.9 \xff\n")
    with pytest.raises(MotFormatError) as error:
        read_detections(det)
    assert one_line(error).startswith(f"{det}:2: detection file is not UTF-8 text (byte 0xff")


def test_the_huge_box_of_the_issue_is_refused_naming_file_and_line(tmp_path: Path) -> None:
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,20,30,40,0.9,-1,-1,-1\n" + HUGE_BOX_ROW)
    with pytest.raises(MotFormatError) as error:
        read_detections(det)
    assert one_line(error) == (
        f"{det}:2: box x=100 y=100 w=1e+160 h=1e+160 cannot be real: a value is beyond ±1e+06 px"
    )
    for reader in (read_ground_truth, read_results):
        table = tmp_path / "table.txt"
        table.write_text("1,1,10,20,30,40,1,-1,-1,-1\n2,1,100,100,1e160,1e160,1,-1,-1,-1\n")
        with pytest.raises(MotFormatError, match=r"table.txt:2: box x=100 .* cannot be real"):
            reader(table)


def test_a_box_far_larger_than_the_image_is_refused_before_the_first_frame(tmp_path: Path) -> None:
    folder = make_sequence(tmp_path / "S")
    det = folder / "det" / "det.txt"
    det.parent.mkdir()
    det.write_text("1,-1,10,20,30,40,0.9\n2,-1,100,100,5000,3000,0.9\n")
    with pytest.raises(MotFormatError) as error:
        DetectionFileDetector(det).check_sequence(MotSequence(folder).info)
    message = one_line(error)
    assert message.startswith(f"{det}:2: box x=100 y=100 w=5000 h=3000 in frame 2 cannot be real: ")
    assert message.endswith(
        "a box must lie within 4 image sizes of the 64x48 image (x -256..320, y -192..240)"
    )
    perception = Perception(DetectionFileDetector(det))
    with pytest.raises(MotFormatError, match=r"det.txt:2: box x=100"):
        next(perception.frames(MotSequence(folder)))


class HugeBoxDetector:
    cheap = True

    def describe(self) -> dict:
        return {"kind": "huge"}

    def check_sequence(self, info: object) -> None:
        """Its boxes come from nowhere: the frame check is what is under test."""

    def detect(self, frame: FrameContext) -> np.ndarray:
        return np.array([[100.0, 100.0, 1e160, 1e160, 0.9]])


def test_a_detector_returning_a_box_that_cannot_be_real_names_the_frame(tmp_path: Path) -> None:
    folder = make_sequence(tmp_path / "S")
    with pytest.raises(InputError) as error:
        next(Perception(HugeBoxDetector()).frames(MotSequence(folder)))
    assert one_line(error).startswith(
        f"{folder}: frame 1: detector returned the box (100, 100, 1e+160, 1e+160), which cannot be real"
    )


def test_the_results_writer_never_writes_a_non_finite_row() -> None:
    rows = [(1, 8, np.array([1.0, 2.0, 3.0, 4.0])), (2, 8, np.array([-np.inf, np.nan, np.inf, np.nan]))]
    with pytest.raises(InputError) as error:
        format_results(rows)
    assert one_line(error) == (
        "frame 2, track 8: the tracker's box (-inf, nan, inf, nan) is not finite (an input value is out of "
        "range); no results file written"
    )


@pytest.mark.parametrize(
    ("reader", "row", "message"),
    [
        (read_ground_truth, "1,1e20,10,20,30,40,1,-1,-1,-1", "id 1e+20 is beyond ±2147483647"),
        (read_results, "1,1e20,10,20,30,40,1,-1,-1,-1", "track id 1e+20 is beyond ±2147483647"),
        (read_results, "1e20,3,10,20,30,40,1,-1,-1,-1", "frame 1e+20 is beyond 2147483647"),
        (read_detections, "1e20,-1,10,20,30,40,0.9", "frame 1e+20 is beyond 2147483647"),
    ],
)
def test_huge_ids_and_frames_are_refused_not_overflowed(
    tmp_path: Path, reader, row: str, message: str
) -> None:
    path = tmp_path / "table.txt"
    path.write_text(f"1,1,10,20,30,40,1,-1,-1,-1\n{row}\n")
    with pytest.raises(MotFormatError) as error:
        reader(path)
    assert one_line(error) == f"{path}:2: {message}"


def test_a_truncated_jpeg_is_refused_naming_the_frame_without_libjpeg_noise(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    folder = make_sequence(tmp_path / "S")
    image = folder / "img1" / "000002.jpg"
    data = image.read_bytes()
    image.write_bytes(data[:-40])  # cut inside the scan, as a copy that stopped half-way
    sequence = MotSequence(folder)
    assert sequence.image(1).shape == (48, 64, 3)
    with pytest.raises(InputError) as error:
        sequence.image(2)
    assert one_line(error) == f"{image}: the JPEG of frame 2 is truncated (no end marker)"
    assert capfd.readouterr().err == ""


def test_duplicate_names_in_a_split_are_refused_and_hidden_folders_skipped(tmp_path: Path) -> None:
    split = tmp_path / "train"
    make_sequence(split / "A", name="TUD-Campus")
    make_sequence(split / "B", name="TUD-Campus")
    with pytest.raises(InputError) as error:
        open_sequences(str(split))
    assert one_line(error) == (
        f"{split}: A/ and B/ both have name=TUD-Campus in seqinfo.ini; sequence names must differ (they "
        "name the outputs)"
    )
    (split / "B").rename(split / ".B.4242-deadbeef.staging")  # what a killed copy or export leaves
    assert [s.info.name for s in open_split(split)] == ["TUD-Campus"]


def test_detections_beyond_the_sequence_are_said_once(tmp_path: Path) -> None:
    folder = make_sequence(tmp_path / "S", length=3)
    det = tmp_path / "det.txt"
    det.write_text("1,-1,1,1,10,20,0.9\n4,-1,1,1,10,20,0.9\n7,-1,1,1,10,20,0.9\n7,-1,5,1,10,20,0.9\n")
    detector = DetectionFileDetector(det)
    with pytest.warns(InputWarning) as caught:
        frames = list(Perception(detector).frames(MotSequence(folder)))
        list(Perception(detector).frames(MotSequence(folder)))
    assert [str(w.message) for w in caught] == [
        f"{det}: 3 detections in frames 4..7 are beyond the sequence's 3 frames and are not used"
    ]
    assert [f.detections.shape[0] for f in frames] == [1, 0, 0]
    det.write_text("1,-1,1,1,10,20,0.9\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        list(Perception(DetectionFileDetector(det)).frames(MotSequence(folder)))


def test_a_seqlength_beyond_the_images_is_refused_naming_the_last_image(tmp_path: Path) -> None:
    """Issue 25, item 10: seqLength=2000000000 beside 3 images (and a detections file, so that no image
    is read) tracked empty frames for days; the images say how long the sequence is."""
    folder = tmp_path / "S"
    (folder / "img1").mkdir(parents=True)
    for frame in (1, 2, 3):
        cv2.imwrite(str(folder / "img1" / f"{frame:06d}.jpg"), np.zeros((48, 64, 3), np.uint8))
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name="S", rate="25", length=5))
    with pytest.raises(InputError) as error:
        MotSequence(folder)
    assert one_line(error) == (
        f"{folder / 'seqinfo.ini'}: seqLength=5, but the last image in img1/ is 000003.jpg; correct seqLength"
    )
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name="S", rate="25", length=3))
    assert MotSequence(folder).info.length == 3
    for image in (folder / "img1").iterdir():
        image.unlink()  # no images at all: nothing to check against (detections alone are run)
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name="S", rate="25", length=5))
    assert MotSequence(folder).info.length == 5


def test_a_zero_byte_image_is_one_line(tmp_path: Path) -> None:
    """Issue 25, item 6: OpenCV's `!buf.empty()` assertion had come out as a traceback."""
    folder = tmp_path / "S"
    (folder / "img1").mkdir(parents=True)
    cv2.imwrite(str(folder / "img1" / "000001.jpg"), np.zeros((48, 64, 3), np.uint8))
    (folder / "img1" / "000002.jpg").write_bytes(b"")
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name="S", rate="25", length=2))
    with pytest.raises(InputError) as error:
        MotSequence(folder).image(2)
    assert one_line(error) == f"{folder / 'img1' / '000002.jpg'}: the image of frame 2 is empty (0 bytes)"
