"""Flags that are applied or refused, and messages that say what happened (issue 25, item 12): --seeds
outside the depth-noise study, a scenario name shadowed by a file of that name, a detections "file" that
is a device, a folder or a link loop, an output folder through a link loop, diffs of recordings of
different lengths, and an interrupted run that wrote nothing."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from tests.helpers import paused_run
from tests.helpers.cli import one_line_error, run_cli

SEQINFO = "[Sequence]\nname=S\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=640\nimHeight=480\n"


@pytest.mark.parametrize(
    ("study", "seeds", "message"),
    [
        ("components", "0,1", "--seeds: only --study depth-noise runs every scenario once per seed"),
        ("components", ",", "--seeds ',': expected non-negative integers separated by commas"),
        ("depth-noise", "-1,-2", "--seeds '-1,-2': expected non-negative integers separated by commas"),
    ],
)
def test_seeds_are_applied_or_refused(
    capsys, tmp_path: Path, cache: Path, study: str, seeds: str, message: str
) -> None:
    """--seeds had been ignored outside depth-noise, `--seeds ,` with it."""
    args = ("ablate", "demo", "--study", study, "--seeds", seeds, "--frames", "3", "--no-progress")
    code, printed, err = run_cli(capsys, *args, "--out", tmp_path / "out")
    assert one_line_error(code, err).startswith(message)
    assert printed == "" and not (tmp_path / "out").exists()


def test_a_scenario_name_shadowed_by_a_file_says_which_was_meant(
    capsys, tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`echo x > approach; grasp-viewer run approach` had said "not a video file"."""
    monkeypatch.chdir(tmp_path)
    Path("approach").write_text("x\n")
    code, _, err = run_cli(capsys, "run", "approach", "--frames", "2", "--no-record", "--no-progress")
    assert one_line_error(code, err) == (
        "approach: names both the scenario approach and the file ./approach here; write scenario:approach "
        "for the scenario or ./approach for the file"
    )
    code, _, err = run_cli(
        capsys, "run", "scenario:approach", "--frames", "2", "--no-record", "--no-progress"
    )
    assert code == 0, err


@pytest.mark.parametrize(
    ("make", "kind"),
    [
        (lambda tmp: Path("/dev/zero"), "is a device, not a file"),
        (lambda tmp: tmp, "is a folder"),
        (lambda tmp: loop(tmp), "is a symbolic link loop"),
        (lambda tmp: tmp / "none.txt", "does not exist"),
    ],
    ids=["device", "folder", "link loop", "missing"],
)
def test_a_detections_path_that_is_not_a_file_says_what_it_is(
    capsys, tmp_path: Path, cache: Path, make, kind: str
) -> None:
    """All four had been "detections file does not exist"."""
    sequence = tmp_path / "S"
    sequence.mkdir()
    (sequence / "seqinfo.ini").write_text(SEQINFO)
    detections = make(tmp_path)
    args = ("run", sequence, "--preset", "ocsort", "--detections", detections, "--no-record", "--no-progress")
    code, _, err = run_cli(capsys, *args, "--out", tmp_path / "out")
    assert one_line_error(code, err) == f"{detections}: detections file {kind}"


def loop(folder: Path) -> Path:
    (folder / "a").symlink_to(folder / "b")
    (folder / "b").symlink_to(folder / "a")
    return folder / "a"


def test_an_output_folder_through_a_link_loop_is_not_called_a_file(
    capsys, tmp_path: Path, cache: Path
) -> None:
    code, _, err = run_cli(
        capsys, "run", "demo", "--frames", "2", "--no-record", "--out", loop(tmp_path) / "out"
    )
    assert one_line_error(code, err) == f"{tmp_path / 'a'}: is a symbolic link loop, not a folder for outputs"


def test_recordings_of_different_lengths_are_compared_on_what_both_hold(
    capsys, tmp_path: Path, cache: Path
) -> None:
    for frames in ("3", "5"):
        args = ("run", "demo", "--frames", frames, "--record", "light", "--no-progress")
        code, _, err = run_cli(capsys, *args, "--out", tmp_path)
        assert code == 0, err
    short, long = (tmp_path / f"demo__grasptrack__frames-{n}.rrd" for n in (3, 5))
    code, _, err = run_cli(capsys, "diff", short, long, "--out", tmp_path / "diff")
    assert code == 0, err
    warning = (
        f"{short} holds 3 frames (1..3), {long} 5 frames (1..5): only the 3 frames both hold are compared"
    )
    assert f"grasp-viewer: warning: {warning}" in err


def test_a_run_stopped_before_its_first_frame_says_it_wrote_nothing(tmp_path: Path) -> None:
    """It had said "interrupted after 0 frames; keeping what was done" and written an empty results file
    over the one that was there."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "demo.txt").write_text("an earlier run's results\n")
    process = paused_run.start(tmp_path / "cache", "tracking", 1, "run", "demo", "--no-record", "--out", out,
                               "--no-progress")  # fmt: skip
    paused_run.wait_until_paused(process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130, err.decode()
    assert "interrupted before the first frame; no results written" in err.decode()
    assert "keeping what was done" not in err.decode()
    assert (out / "demo.txt").read_text() == "an earlier run's results\n"
