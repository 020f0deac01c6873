"""Outputs of the commands (issue 12, cases 1, 7 and 10): one run per output (a second run on the same
output stops at once, in one line, and the first publishes a recording that opens), outputs that cannot
be written refused in one line with exit code 2 before any tracking, and what a killed run left behind
cleared by the next run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli
from tests.helpers.paused_run import start, wait_until_paused
from tests.helpers.read_only import read_only_folder

GRASP_VIEWER = Path(sys.executable).with_name("grasp-viewer")
RERUN = Path(sys.executable).with_name("rerun")


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    (line,) = err.splitlines()
    assert line.startswith("grasp-viewer: error: ")
    return line.removeprefix("grasp-viewer: error: ")


def run_demo(capsys: pytest.CaptureFixture[str], out: Path, *more: str | Path) -> tuple[int, str, str]:
    return run_cli(capsys, "run", "demo", "--frames", "3", "--out", out, "--no-progress", *more)


# --- one run per output -----------------------------------------------------------------------------
@pytest.mark.slow
def test_a_second_run_on_the_same_output_stops_at_once_and_the_first_publishes(tmp_path: Path) -> None:
    """The issue's `run demo --frames 20 --out same` twice at the same time: the second says in one line
    that another run owns the output (exit 2) and writes nothing; the first's recording opens."""
    same = tmp_path / "same"
    first = start(tmp_path / "cache", "recording", 7, "run", "demo", "--frames", "20", "--out", same)
    wait_until_paused(first)  # it holds its outputs and is writing its recording
    env = {**os.environ, "GRASP_CACHE_DIR": str(tmp_path / "cache")}
    second = subprocess.run(
        [str(GRASP_VIEWER), "run", "demo", "--frames", "20", "--out", str(same), "--no-progress"],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert one_line_error(second.returncode, second.stderr) == (
        f"{same / 'demo.txt'}: another run (pid {first.pid}) is writing this output; wait for it or choose "
        "another output folder"
    )
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err.decode()
    assert sorted(p.name for p in same.iterdir()) == ["demo.txt", "demo__grasptrack__frames-20.rrd"]
    recording = open_recording(same / "demo__grasptrack__frames-20.rrd")
    assert recording.complete and recording.frames.tolist() == list(range(1, 21))
    verified = subprocess.run(
        [str(RERUN), "rrd", "verify", str(same / "demo__grasptrack__frames-20.rrd")], check=False
    )
    assert verified.returncode == 0


# --- outputs that cannot be written -----------------------------------------------------------------
def test_a_read_only_output_folder(capsys, tmp_path: Path, cache: Path) -> None:
    with read_only_folder(tmp_path / "ro") as ro:
        for out in (ro, ro / "sub"):
            code, printed, err = run_demo(capsys, out)
            assert one_line_error(code, err).startswith(f"{out}: cannot write outputs here (")
            assert printed == ""  # refused before tracking: nothing was tracked, nothing printed


def test_a_read_only_empty_cache(capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with read_only_folder(tmp_path / "cache") as cache:
        monkeypatch.setenv("GRASP_CACHE_DIR", str(cache))
        code, printed, err = run_demo(capsys, tmp_path / "out")
        line = one_line_error(code, err)
        assert line.startswith(f"{cache}: cannot write the perception cache here (")
        assert line.endswith("; choose another with --cache-dir, or pass --no-cache")
    assert printed == "" and not (tmp_path / "out" / "demo.txt").exists()
    code, _, err = run_demo(capsys, tmp_path / "out", "--no-cache")
    assert code == 0, err


@pytest.mark.parametrize("in_the_way", ["demo.txt", "demo__grasptrack__frames-3.rrd"])
def test_a_folder_where_an_output_file_goes(capsys, tmp_path: Path, cache: Path, in_the_way: str) -> None:
    (tmp_path / "out" / in_the_way).mkdir(parents=True)
    code, printed, err = run_demo(capsys, tmp_path / "out")
    assert one_line_error(code, err) == (
        f"{tmp_path / 'out' / in_the_way}: is a folder; the output file cannot be written there"
    )
    assert printed == "" and [p.name for p in (tmp_path / "out").iterdir()] == [in_the_way]


def test_out_naming_a_file(capsys, tmp_path: Path, cache: Path) -> None:
    (tmp_path / "file").write_text("mine")
    code, _, err = run_demo(capsys, tmp_path / "file")
    assert one_line_error(code, err) == f"{tmp_path / 'file'}: is a file, not a folder for outputs"
    assert (tmp_path / "file").read_text() == "mine"


@pytest.fixture(scope="module")
def light_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("light")
    env = {**os.environ, "GRASP_CACHE_DIR": str(folder / "cache")}
    command = [str(GRASP_VIEWER), "run", "demo", "--frames", "3", "--record", "light", "--out", str(folder)]
    subprocess.run([*command, "--no-progress"], env=env, check=True, capture_output=True)
    return folder / "demo__grasptrack__frames-3.rrd"


def test_replay_export_to_a_folder(capsys, tmp_path: Path, light_recording: Path) -> None:
    (tmp_path / "dir").mkdir()
    code, printed, err = run_cli(capsys, "replay", light_recording, "--export", tmp_path / "dir")
    assert (
        one_line_error(code, err)
        == f"{tmp_path / 'dir'}: is a folder; the output file cannot be written there"
    )
    assert printed == ""


@pytest.mark.parametrize("flag", ["--json", "--report"])
def test_diff_outputs_in_the_way_are_refused_before_the_runs(
    capsys, tmp_path: Path, cache: Path, flag: str
) -> None:
    (tmp_path / "dir").mkdir()
    out = tmp_path / "out"
    code, printed, err = run_cli(
        capsys, "diff", "demo", "--frames", "3", flag, tmp_path / "dir", "--out", out
    )
    assert (
        one_line_error(code, err)
        == f"{tmp_path / 'dir'}: is a folder; the output file cannot be written there"
    )
    assert printed == "" and not list(out.glob("*.rrd")) and not cache.exists()  # nothing was tracked


def test_diff_of_two_recordings_checks_its_report_first(
    capsys, tmp_path: Path, light_recording: Path
) -> None:
    (tmp_path / "dir").mkdir()
    code, printed, err = run_cli(
        capsys, "diff", light_recording, light_recording, "--report", tmp_path / "dir"
    )
    assert (
        one_line_error(code, err)
        == f"{tmp_path / 'dir'}: is a folder; the output file cannot be written there"
    )
    assert printed == ""


SWEEPS = {
    "demo__frames-3__components.csv": ("ablate", "demo"),
    "demo__frames-3__components.png": ("ablate", "demo"),
    "demo__frames-3__tune.csv": ("tune", "demo", "--param", "occlusion_alpha=1:5"),
}


@pytest.mark.parametrize(("in_the_way", "command"), SWEEPS.items())
def test_sweep_outputs_in_the_way_are_refused_before_the_runs(
    capsys, tmp_path: Path, cache: Path, in_the_way: str, command: tuple[str, ...]
) -> None:
    (tmp_path / "out" / in_the_way).mkdir(parents=True)
    code, printed, err = run_cli(capsys, *command, "--frames", "3", "--out", tmp_path / "out")
    assert one_line_error(code, err) == (
        f"{tmp_path / 'out' / in_the_way}: is a folder; the output file cannot be written there"
    )
    assert printed == "" and not cache.exists()  # nothing was run


def test_scenarios_export_into_a_file(capsys, tmp_path: Path) -> None:
    (tmp_path / "file").write_text("mine")
    code, printed, err = run_cli(capsys, "scenarios", "export", "demo", tmp_path / "file", "--frames", "2")
    assert one_line_error(code, err) == f"{tmp_path / 'file'}: is a file, not a folder for outputs"
    assert printed == "" and (tmp_path / "file").read_text() == "mine"


# --- what a killed run leaves behind ------------------------------------------------------------------
def test_a_run_clears_what_a_killed_run_left_and_keeps_a_live_writers(
    capsys, tmp_path: Path, cache: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    dead = 2**22 + 1  # above Linux's largest pid: no process has it
    stale = [out / f".demo.txt.{dead}-deadbeef.tmp", out / f".demo__diff.rrd.{dead}-deadbeef.staging"]
    stale[0].write_text("half a results file")
    (stale[1] / "voxel.rrd").parent.mkdir()
    (stale[1] / "voxel.rrd").write_text("half a recording")
    live = out / ".demo.txt.1-cafef00d.tmp"  # pid 1 is running: its writer may still be at work
    live.write_text("")
    code, _, err = run_demo(capsys, out)
    assert code == 0, err
    assert not any(p.exists() for p in stale) and live.exists()
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [live.name, "demo.txt", "demo__grasptrack__frames-3.rrd"]
    )
