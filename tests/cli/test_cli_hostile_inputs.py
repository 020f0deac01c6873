"""The hostile inputs of issue 12 through `grasp-viewer run` as it is: one line, exit 2, nothing written
outside the output folder or the cache root (the library checks; the CLI only prints InputError)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.cli import run_cli

SEQINFO = "[Sequence]\nname={name}\nimDir=img1\nframeRate={rate}\nseqLength=3\nimWidth=640\nimHeight=480\n"
DETECTIONS = "1,-1,10,20,30,60,0.9\n2,-1,12,20,30,60,0.9\n3,-1,14,20,30,60,0.9\n"


def sequence(folder: Path, name: str, rate: str = "25", detections: str = DETECTIONS) -> Path:
    (folder / "det").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(SEQINFO.format(name=name, rate=rate))
    (folder / "det" / "det.txt").write_text(detections)
    return folder


def run(capsys: pytest.CaptureFixture[str], target: Path, out: Path) -> tuple[int, str, str]:
    return run_cli(
        capsys, "run", target, "--preset", "ocsort", "--detector", "public", "--no-record", "--out", out,
        "--no-progress",
    )  # fmt: skip


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    (line,) = err.splitlines()
    return line


def files_under(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


@pytest.mark.parametrize("name", ["../../ESCAPED", "/tmp/ESCAPED", "a/b"])
def test_a_sequence_name_cannot_write_outside_the_output_folder(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    folder = sequence(tmp_path / "data" / "deep" / "seq", name)
    before = files_under(tmp_path)
    code, _, err = run(capsys, folder, tmp_path / "data" / "deep" / "out")
    assert one_line_error(code, err) == (
        f"grasp-viewer: error: {folder / 'seqinfo.ini'}: sequence name {name!r} cannot name output files: "
        "it holds a path separator"
    )
    assert files_under(tmp_path) == before and not Path("/tmp/ESCAPED.txt").exists()


def test_the_huge_box_of_the_issue_is_one_line_and_writes_no_results(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    folder = sequence(tmp_path / "S", "S", detections=DETECTIONS + "2,-1,100,100,1e160,1e160,42.8,-1,-1,-1\n")
    code, _, err = run(capsys, folder, tmp_path / "out")
    assert one_line_error(code, err) == (
        f"grasp-viewer: error: {folder / 'det' / 'det.txt'}:4: box x=100 y=100 w=1e+160 h=1e+160 cannot "
        "be real: a value is beyond ±1e+06 px"
    )
    assert not (tmp_path / "out").exists()


def test_duplicate_sequence_names_in_a_split_are_refused(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    sequence(tmp_path / "split" / "A", "TUD-Campus")
    sequence(tmp_path / "split" / "B", "TUD-Campus")
    code, _, err = run(capsys, tmp_path / "split", tmp_path / "out")
    assert "A/ and B/ both have name=TUD-Campus in seqinfo.ini" in one_line_error(code, err)
    assert not (tmp_path / "out").exists()


def test_a_bom_is_accepted_and_a_nan_frame_rate_refused(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    folder = sequence(tmp_path / "S", "S")
    for path in (folder / "seqinfo.ini", folder / "det" / "det.txt"):
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    code, _, err = run(capsys, folder, tmp_path / "out")
    assert code == 0, err
    assert (tmp_path / "out" / "S.txt").is_file()
    nan_rate = sequence(tmp_path / "N", "N", rate="nan")
    code, _, err = run(capsys, nan_rate, tmp_path / "out")
    assert one_line_error(code, err).endswith("frameRate='nan' must be a positive finite number")
