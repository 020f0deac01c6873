"""SIGTERM and SIGHUP stop a command as Ctrl-C does, and a signal the command was started with ignored stays
ignored (issue 25, items 4 and 7), with real processes and real signals.

A stopped command keeps what Ctrl-C keeps (a run's results and recording hold the same frames; a split's
finished sequences and its index), removes its temporaries, exits 128 + the signal (130, 143, 129) and
leaves no process behind: a split diff's workers and the forkserver they were forked from end before it
does. A parent that ignores SIGINT (a script's background job) or SIGHUP (`nohup`) passes that on, and
the command then keeps running to the end: never 0 with a partial result."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers import paused_run, paused_workers
from tests.helpers.report_html import parse_index
from tests.helpers.split_scenes import PERCEPTION, SCENES

pytestmark = pytest.mark.slow

STOPS = {"SIGTERM": (signal.SIGTERM, 143), "SIGHUP": (signal.SIGHUP, 129)}
PAUSE_AT = 7
DEMO_FRAMES = 120


def results_frames(path: Path) -> list[int]:
    return sorted({int(line.split(",")[0]) for line in path.read_text().splitlines()})


@pytest.mark.parametrize("stop", STOPS)
def test_sigterm_and_sighup_stop_a_run_as_ctrl_c_does(tmp_path: Path, stop: str) -> None:
    signum, code = STOPS[stop]
    out = tmp_path / "out"
    process = paused_run.start(
        tmp_path / "cache", "tracking", PAUSE_AT, "run", "demo", "--out", out, "--no-progress"
    )
    paused_run.wait_until_paused(process)
    process.send_signal(signum)
    _, err = process.communicate(timeout=300)
    assert process.returncode == code, err.decode()
    assert b"Traceback" not in err and f"interrupted after {PAUSE_AT - 1} frames".encode() in err
    assert sorted(p.name for p in out.iterdir()) == ["demo.txt", "demo__grasptrack.rrd"]  # nothing partial
    recording = open_recording(out / "demo__grasptrack.rrd")
    assert recording.properties.status == "interrupted"
    assert recording.frames.tolist() == results_frames(out / "demo.txt") == list(range(1, PAUSE_AT))


@pytest.mark.parametrize(
    ("ignored", "sent"), [(signal.SIGINT, signal.SIGINT), (signal.SIGHUP, signal.SIGHUP)]
)
def test_a_run_started_with_a_signal_ignored_keeps_running(tmp_path: Path, ignored: int, sent: int) -> None:
    """Item 4: the parent's choice stands; the run ends complete, with 0."""
    out = tmp_path / "out"
    process = paused_run.start(
        tmp_path / "cache",
        "tracking",
        PAUSE_AT,
        "run",
        "demo",
        "--out",
        out,
        "--no-progress",
        ignored=(ignored,),
    )
    paused_run.wait_until_paused(process)
    process.send_signal(sent)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 0, err.decode()
    assert results_frames(out / "demo.txt") == list(range(1, DEMO_FRAMES + 1))
    assert open_recording(out / "demo__grasptrack.rrd").properties.status == "complete"


def test_sigterm_to_a_diff_writes_nothing_and_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    process = paused_run.start(
        tmp_path / "cache",
        "tracking",
        20 + 3,
        "diff",
        "demo",
        "--frames",
        "20",
        "--out",
        out,
        "--no-progress",
    )  # the second run's third frame
    paused_run.wait_until_paused(process)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 143, err.decode()
    assert b"Traceback" not in err and b"interrupted: nothing compared, nothing written" in err
    assert not out.exists() or list(out.iterdir()) == []  # no scratch recordings, locks or report


@pytest.fixture(scope="module")
def split(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("split") / "synthetic-train"
    for scene in SCENES:
        command = [sys.executable, "-m", "grasp_viewer", "scenarios", "export", scene, str(folder)]
        subprocess.run([*command, "--frames", "20", "--no-progress"], check=True, capture_output=True)
    return folder


@pytest.fixture
def reaped() -> Iterator[list[int]]:
    """Pids a test saw; any still alive at its end are killed (a failing test leaves no paused worker)."""
    pids: list[int] = []
    yield pids
    for pid in pids:
        if paused_workers.alive(pid):
            os.kill(pid, signal.SIGKILL)


def stopped_split(
    folder: Path, split: Path, reaped: list[int], signum: int, *, ignored: tuple[int, ...] = ()
) -> tuple[subprocess.Popen[str], Path, list[int]]:
    """`diff SPLIT --workers 2` with both workers paused at their 3rd update, then `signum` sent: to the
    command alone when it was started as in a terminal, else to its whole process group (as a terminal's
    Ctrl-C reaches a background job); the workers are released. (process, out, every process below it)"""
    out = folder / "out"
    args = ("diff", split, "--out", out, "--workers", "2", "--json", folder / "index.json", "--no-progress")
    process = paused_workers.start(
        folder, 3, *args, *PERCEPTION, ignored=ignored, GRASP_CACHE_DIR=str(folder / "cache")
    )
    reaped.append(process.pid)
    paused_workers.wait_until_paused(process, folder, workers=2)
    below = paused_workers.descendants(process.pid)
    reaped += below
    if ignored:
        os.killpg(process.pid, signum)
        paused_workers.release(folder)
    else:
        process.send_signal(signum)
    process.communicate(timeout=600)
    return process, out, below


@pytest.mark.parametrize("stop", STOPS)
def test_a_stopped_split_diff_stops_its_workers_and_forkserver(
    tmp_path: Path, split: Path, reaped: list[int], stop: str
) -> None:
    """Item 7: SIGTERM had left the forkserver and both workers running, reparented, writing into --out."""
    signum, code = STOPS[stop]
    process, out, below = stopped_split(tmp_path, split, reaped, signum)
    assert process.returncode == code, process.stderr
    assert len(below) >= 3  # the forkserver and its two workers
    assert [pid for pid in below if paused_workers.alive(pid)] == []
    index = parse_index((out / "synthetic-train__diff-index.html").read_text())
    assert index.rows == [] and all(scene in index.unfinished for scene in SCENES)
    assert sorted(p.name for p in out.iterdir()) == ["synthetic-train__diff-index.html"]  # nothing partial


def test_a_split_diff_started_with_sigint_ignored_finishes(
    tmp_path: Path, split: Path, reaped: list[int]
) -> None:
    """Item 4: Ctrl-C reaching the group of a command started with SIGINT ignored; its pool workers had
    installed a handler of their own, stopped their runs, and the command exited 130 with none compared."""
    process, _, _ = stopped_split(tmp_path, split, reaped, signal.SIGINT, ignored=(signal.SIGINT,))
    assert process.returncode == 0, process.stderr
    payload = json.loads((tmp_path / "index.json").read_text())
    assert sorted(s["name"] for s in payload["sequences"]) == sorted(SCENES) and payload["unfinished"] == []


@pytest.mark.parametrize(
    "command",
    [
        ("ablate", "demo", "crossing", "--study", "projection"),
        ("tune", "demo", "crossing", "--param", "occlusion_alpha=1:5", "--samples", "2"),
    ],
    ids=["ablate", "tune"],
)
def test_sigterm_to_a_sweep_writes_no_table_and_leaves_no_process(
    tmp_path: Path, reaped: list[int], command: tuple[str, ...]
) -> None:
    out = tmp_path / "out"
    process = paused_workers.start(
        tmp_path, 3, *command, "--frames", "10", "--workers", "2", "--out", out, "--no-progress",
        GRASP_CACHE_DIR=str(tmp_path / "cache"),
    )  # fmt: skip
    reaped.append(process.pid)
    paused_workers.wait_until_paused(process, tmp_path, workers=2)
    below = paused_workers.descendants(process.pid)
    reaped += below
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 143, err
    assert err.strip().splitlines()[-1] == "grasp-viewer: stopped by SIGTERM; no table written", err
    assert "Traceback" not in err
    assert [pid for pid in below if paused_workers.alive(pid)] == []
    assert not out.exists() or list(out.iterdir()) == []
