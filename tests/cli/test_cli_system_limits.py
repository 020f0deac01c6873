"""What the system refuses, said in one line (issue 25, item 6): a write that finds no room (a full disk,
a quota, a file-size limit), an output or cache path longer than the file system allows, and a damaged
video, whose FFmpeg log lines had come before our own."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.cli import run_cli

GRASP_VIEWER = Path(sys.executable).with_name("grasp-viewer")


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    (line,) = err.splitlines()
    assert line.startswith("grasp-viewer: error: ")
    return line.removeprefix("grasp-viewer: error: ")


def test_a_write_that_finds_no_room_is_one_line(tmp_path: Path) -> None:
    """A file-size limit fails a write as a full disk does (EFBIG, ENOSPC alike): the results file had
    come out as `OSError: [Errno 27] File too large` and a traceback."""

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))  # Python ignores SIGXFSZ: the write fails

    out = tmp_path / "out"
    command = [
        str(GRASP_VIEWER),
        "run",
        "demo",
        "--frames",
        "30",
        "--no-record",
        "--no-cache",
        "--out",
        str(out),
    ]
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    done = subprocess.run(
        [*command, "--no-progress"], env=env, preexec_fn=limit_file_size, capture_output=True, text=True
    )
    assert (
        one_line_error(done.returncode, done.stderr) == f"{out / 'demo.txt'}: cannot write (File too large)"
    )
    assert not out.exists()  # no temporary left, nor the folder made for it


def long_path(root: Path, characters: int) -> Path:
    """A path of about `characters` characters under root, in names of 200 (each within NAME_MAX)."""
    return root.joinpath(*["d" * 200] * (characters // 201))


def test_an_output_or_cache_path_beyond_path_max_is_one_line(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    too_long = long_path(tmp_path, 5000)
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "2", "--no-record", "--out", too_long)
    line = one_line_error(code, err)
    assert line.endswith("characters): the path is too long for outputs (File name too long)")
    assert line.startswith(str(tmp_path)[:80]) and "…" in line
    monkeypatch.setenv("GRASP_CACHE_DIR", str(too_long))
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "2", "--no-record", "--out", tmp_path / "out")
    assert "the path is too long for the perception cache (File name too long)" in one_line_error(code, err)
    assert not (tmp_path / "out").exists()


def test_a_file_name_whose_temporary_would_be_too_long_is_refused_first(capsys, tmp_path: Path) -> None:
    """A 240-character name fits NAME_MAX, but its temporary (`.<name>.<pid>-<token>.tmp`) does not: the
    write at the end would fail after the work."""
    results = tmp_path / "results"
    results.mkdir()
    (results / "SEQ.txt").write_text("1,1,10,10,20,30,1,-1,-1,-1\n")
    gt = tmp_path / "gt" / "SEQ"
    (gt / "gt").mkdir(parents=True)
    (gt / "seqinfo.ini").write_text(
        "[Sequence]\nname=SEQ\nimDir=img1\nframeRate=25\nseqLength=1\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    (gt / "gt" / "gt.txt").write_text("1,1,10,10,20,30,1,-1,-1,-1\n")
    target = tmp_path / f"{'j' * 240}.json"
    code, out, err = run_cli(capsys, "eval", "--gt", gt.parent, "--results", results, "--json", target)
    assert one_line_error(code, err).endswith("the path is too long for outputs (File name too long)")
    assert out == ""


def test_a_damaged_video_is_one_line_without_ffmpegs_own(tmp_path: Path) -> None:
    video = tmp_path / "walk.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 25, (64, 48))
    for value in range(30):
        writer.write(np.full((48, 64, 3), value * 8, np.uint8))
    writer.release()
    data = video.read_bytes()
    video.write_bytes(data[: len(data) // 2])  # the index (moov atom) is at the end: cut off
    done = subprocess.run(
        [
            str(GRASP_VIEWER),
            "run",
            str(video),
            "--no-record",
            "--out",
            str(tmp_path / "out"),
            "--no-progress",
        ],
        env={**os.environ, "GRASP_CACHE_DIR": str(tmp_path / "cache")},
        capture_output=True,
        text=True,
    )
    assert one_line_error(done.returncode, done.stderr) == f"{video}: OpenCV cannot open this video"
