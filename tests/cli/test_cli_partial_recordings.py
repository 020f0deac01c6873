"""Partial recordings (issue 25, item 5), with real processes: a run that fails half-way leaves no partial
file; a killed run's partial file is read (even cut inside a message, as a full disk leaves it) and goes
once the same recording is written again; replay says in one line what it read."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli
from tests.helpers.paused_run import start, wait_until_paused

pytestmark = pytest.mark.slow

PERCEPTION = ["--detector", "public", "--reid", "none", "--depth", "precomputed", "--masks", "precomputed"]


def exported(tmp_path: Path) -> Path:
    folder = tmp_path / "scenes"
    command = [
        sys.executable,
        "-m",
        "grasp_viewer",
        "scenarios",
        "export",
        "crossing",
        folder,
        "--frames",
        "6",
    ]
    subprocess.run([*map(str, command), "--no-progress"], check=True, capture_output=True)
    return folder / "crossing"


def test_a_run_that_fails_half_way_leaves_no_partial_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    sequence = exported(tmp_path)
    flags = [
        *PERCEPTION,
        "--depth-dir",
        sequence / "depth",
        "--masks-dir",
        sequence / "masks",
        "--no-progress",
    ]
    code, _, err = run_cli(capsys, "run", sequence, *flags, "--out", tmp_path / "first")
    assert code == 0, err
    # Frame 4's image is cut short after the run cached it: the next run finds out at frame 4.
    image = sequence / "img1" / "000004.jpg"
    image.write_bytes(image.read_bytes()[:2000])
    out = tmp_path / "second"
    code, _, err = run_cli(capsys, "run", sequence, *flags, "--out", out)
    assert code == 2
    assert err.strip().splitlines()[-1] == (
        f"grasp-viewer: error: {image}: the JPEG of frame 4 is truncated (no end marker)"
    )
    assert not out.exists() or list(out.iterdir()) == []


def test_a_killed_runs_partial_recording_goes_when_the_recording_is_written_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    arguments = ["run", "demo", "--frames", "8", "--out", out, "--no-progress"]
    process = start(tmp_path / "cache", "recording", 7, *arguments)
    wait_until_paused(process)
    process.kill()
    process.communicate(timeout=60)
    (partial,) = out.glob("*.partial")
    # Cut inside its last message, as a full disk leaves a file: the frames before it are read.
    partial.write_bytes(partial.read_bytes()[:-3000])
    # In a process of its own: Rerun's log lines go to the process's stderr, which capsys does not see.
    replay = [sys.executable, "-m", "grasp_viewer", "replay", str(partial)]
    replayed = subprocess.run(replay, capture_output=True, text=True, timeout=120)
    assert replayed.returncode == 0 and replayed.stderr == ""  # not Rerun's "Ignoring the incomplete..."
    said = " ".join(replayed.stdout.split())
    assert "no footer (the writing process was killed or its disk filled up); read the 5 frames" in said
    assert "5 recorded (1..5)" in said
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    code, _, err = run_cli(capsys, *arguments)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["demo.txt", "demo__grasptrack__frames-8.rrd"]
    assert open_recording(out / "demo__grasptrack__frames-8.rrd").frames.tolist() == list(range(1, 9))
