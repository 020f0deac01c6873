"""`grasp-viewer run demo` then `grasp-viewer replay`: summary, a frame's tables, export, re-run."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.cli import run_cli
from tracker.config import TrackerConfig

FRAMES = "24"
RECORDING = f"demo__grasptrack__frames-{FRAMES}.rrd"
"""Its name says the frames: a 24-frame demo is not the 120-frame one."""


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One short traced demo run (full recording) shared by the tests of this module."""
    out = tmp_path_factory.mktemp("replay")
    monkeypatch = pytest.MonkeyPatch()
    monkeypatch.setenv("GRASP_CACHE_DIR", str(out / "cache"))
    from grasp_viewer.cli import main

    try:
        main(["run", "demo", "--frames", FRAMES, "--out", str(out), "--no-progress"])
    except SystemExit as exit_:
        assert exit_.code in (0, None)
    yield out
    monkeypatch.undo()


def test_summary_names_sequence_run_tracks_and_metrics(capsys, demo_run: Path) -> None:
    code, out, err = run_cli(capsys, "replay", demo_run / RECORDING)
    assert code == 0, err
    assert "demo (scenario:demo), 960x540" in out and "grasptrack" in out
    assert f"{FRAMES} recorded (1..{FRAMES})" in out
    assert "metrics (TrackEval definitions)" in out and "HOTA" in out


def test_frame_prints_detections_cost_matrices_and_decisions(capsys, demo_run: Path) -> None:
    code, out, err = run_cli(capsys, "replay", demo_run / RECORDING, "--frame", "12")
    assert code == 0, err
    assert "frame 12: detections" in out and "stage 1 (high scores)" in out
    for cue in ("iou2d", "voxel_iou", "direction", "appearance", "total"):
        assert f"high / {cue}" in out
    code, _, err = run_cli(capsys, "replay", demo_run / RECORDING, "--frame", "999")
    assert code == 2 and "frame 999 is not in the recording" in err and err.count("\n") == 1


def test_export_equals_the_runs_results_file(capsys, demo_run: Path, tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "replay", demo_run / RECORDING, "--export", tmp_path / "r.txt")
    assert code == 0, err
    assert (tmp_path / "r.txt").read_bytes() == (demo_run / "demo.txt").read_bytes()


def test_rerun_tracker_uses_the_cached_perception(capsys, demo_run: Path, monkeypatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(demo_run / "cache"))
    code, out, err = run_cli(
        capsys,
        "replay",
        demo_run / RECORDING,
        "--rerun-tracker",
        "--association",
        "iou2d",
        "--record",
        "light",
        "--out",
        demo_run / "rerun",
        "--no-progress",
    )
    assert code == 0, err
    assert (demo_run / "rerun" / f"demo__grasptrack__association-iou2d__frames-{FRAMES}.rrd").is_file()
    assert (demo_run / "rerun" / "demo.txt").is_file()
    # Detections, depth, masks and embeddings all come from the cache: nothing of them is computed.
    # The run's first line only: under load a later line times the cache reads ("cache detections 0.0 s").
    first_line = out.splitlines()[0]
    assert "cached: detections" in first_line and "detections 0." not in first_line


def test_bad_recordings_exit_2_with_one_line(capsys, tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.rrd"
    corrupt.write_bytes(b"RRF2 this is not a recording")
    code, _, err = run_cli(capsys, "replay", corrupt)
    assert code == 2 and str(corrupt) in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", tmp_path / "missing.rrd")
    assert code == 2 and err.count("\n") == 1


def test_the_summary_names_fields_the_config_has() -> None:
    from grasp_viewer.commands.replay import SUMMARY_FIELDS

    assert set(SUMMARY_FIELDS) <= {f.name for f in dataclasses.fields(TrackerConfig)}


def test_off_a_terminal_tables_keep_every_digit(demo_run: Path) -> None:
    """Issue 25, item 13: piped (no terminal, no COLUMNS), rich had squeezed the tables into 80 columns,
    cutting cells: x1 `456…`, score `0.9…`."""
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    command = [sys.executable, "-m", "grasp_viewer", "replay", str(demo_run / RECORDING), "--frame", "12"]
    done = subprocess.run(command, env=env, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    assert "…" not in done.stdout and "frame 12: detections" in done.stdout
    assert max(len(line) for line in done.stdout.splitlines()) > 80  # a table as wide as its content


@pytest.fixture(scope="module")
def diff_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("diff")
    monkeypatch = pytest.MonkeyPatch()
    monkeypatch.setenv("GRASP_CACHE_DIR", str(out / "cache"))
    from grasp_viewer.cli import main

    try:
        main(["diff", "demo", "--frames", "6", "--record", "light", "--out", str(out), "--no-progress"])
    except SystemExit as exit_:
        assert exit_.code in (0, None)
    monkeypatch.undo()
    return out / "demo__frames-6__diff.rrd"


def test_replay_of_a_diff_recording_describes_every_run(capsys, diff_recording: Path, tmp_path: Path) -> None:
    """Issue 25, item 13: it had described the first run alone, and exported the first run's results."""
    code, out, err = run_cli(capsys, "replay", diff_recording)
    assert code == 0, err
    flat = " ".join(out.split())
    assert "run iou2d" in flat and "run voxel" in flat and flat.count("6 recorded (1..6)") == 2
    code, _, err = run_cli(capsys, "replay", diff_recording, "--export", tmp_path / "r.txt")
    refusal = f"{diff_recording}: holds the runs iou2d, voxel side by side; choose one with --run"
    assert code == 2 and err.strip() == f"grasp-viewer: error: {refusal}"
    for run in ("iou2d", "voxel"):
        code, _, err = run_cli(
            capsys, "replay", diff_recording, "--run", run, "--export", tmp_path / f"{run}.txt"
        )
        assert code == 0, err
    assert (tmp_path / "iou2d.txt").read_text() != (tmp_path / "voxel.txt").read_text()
