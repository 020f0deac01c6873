"""No output replaces an input, and default output names say what made them (issue 25, items 2 and 3).

An output that is one of the command's inputs (the same file once links are resolved) is refused in one
line, exit code 2, before anything is read or run, and the input is left as it was; so is one file named
for two outputs. Without --out a run's results file and recording are named by the tracker, the
perception and the frames, so runs that differ never share a name, and a results file and the recording
of its name always come from one run; a sweep's tables are named by their sequences."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import one_line_error, run_cli

GRASP_VIEWER = Path(sys.executable).with_name("grasp-viewer")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two light recordings of 3-frame demos, A.rrd and B.rrd (the second with 2D IoU)."""
    folder = tmp_path_factory.mktemp("inputs")
    env = {**os.environ, "GRASP_CACHE_DIR": str(folder / "cache")}
    for name, flags in {"A": (), "B": ("--association", "iou2d")}.items():
        out = folder / name
        command = [str(GRASP_VIEWER), "run", "demo", "--frames", "3", "--record", "light", "--out", str(out)]
        subprocess.run([*command, *flags, "--no-progress"], env=env, check=True, capture_output=True)
        (recorded,) = out.glob("*.rrd")
        recorded.rename(folder / f"{name}.rrd")
    return folder


def unchanged(path: Path, before: bytes) -> bool:
    return path.read_bytes() == before


# --- item 2: outputs that are inputs --------------------------------------------------------------------
def test_replay_export_onto_the_recording_it_reads(capsys, recordings: Path, tmp_path: Path) -> None:
    a = recordings / "A.rrd"
    before = a.read_bytes()
    link = tmp_path / "link.rrd"
    link.symlink_to(a)
    for target in (a, link):
        code, out, err = run_cli(capsys, "replay", a, "--export", target)
        assert one_line_error(code, err) == (
            f"{target}: --export would overwrite the recording, an input of this command; choose another file"
        )
        assert out == "" and unchanged(a, before)


def test_view_screenshot_onto_the_recording_it_opens(capsys, recordings: Path) -> None:
    a = recordings / "A.rrd"
    before = a.read_bytes()
    code, out, err = run_cli(capsys, "view", a, "--screenshot", a)
    assert one_line_error(code, err) == (
        f"{a}: --screenshot would overwrite the recording, an input of this command; choose another file"
    )
    assert out == "" and unchanged(a, before)


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (("A.rrd", "B.rrd", "--report", "B.rrd"), "--report"),
        (("A.rrd", "A.rrd", "--json", "A.rrd"), "--json"),
    ],
)
def test_diff_outputs_onto_the_recordings_it_compares(
    capsys, recordings: Path, args: tuple[str, ...], flag: str
) -> None:
    paths = [recordings / a if a.endswith(".rrd") else a for a in args]
    target = paths[-1]
    before = Path(target).read_bytes()
    code, out, err = run_cli(capsys, "diff", *paths)
    assert one_line_error(code, err) == (
        f"{target}: {flag} would overwrite a compared recording, an input of this command; choose another "
        "file"
    )
    assert out == "" and unchanged(Path(target), before)


def test_one_file_for_two_outputs_is_said_as_such(capsys, recordings: Path, tmp_path: Path) -> None:
    """It had said "another run (pid N)", naming its own pid."""
    report = tmp_path / "r.html"
    code, _, err = run_cli(
        capsys, "diff", recordings / "A.rrd", recordings / "B.rrd", "--report", report, "--json", report
    )
    assert one_line_error(code, err) == (
        f"{report}: named by both --report and --json; each output needs a file of its own"
    )
    assert not report.exists()


def test_eval_json_onto_a_results_file_it_evaluates(capsys, tmp_path: Path) -> None:
    gt = tmp_path / "gt" / "SEQ"
    (gt / "gt").mkdir(parents=True)
    (gt / "seqinfo.ini").write_text(
        "[Sequence]\nname=SEQ\nimDir=img1\nframeRate=25\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    (gt / "gt" / "gt.txt").write_text("1,1,10,10,20,30,1,-1,-1,-1\n2,1,11,10,20,30,1,-1,-1,-1\n")
    results = tmp_path / "results"
    results.mkdir()
    (results / "SEQ.txt").write_text("1,1,10,10,20,30,1,-1,-1,-1\n")
    before = (results / "SEQ.txt").read_bytes()
    code, _, err = run_cli(
        capsys, "eval", "--gt", gt.parent, "--results", results, "--json", results / "SEQ.txt"
    )
    assert one_line_error(code, err) == (
        f"{results / 'SEQ.txt'}: --json would overwrite the results of SEQ, an input of this command; choose "
        "another file"
    )
    assert unchanged(results / "SEQ.txt", before)
    seqinfo = gt / "seqinfo.ini"
    code, _, err = run_cli(capsys, "eval", "--gt", gt.parent, "--results", results, "--json", seqinfo)
    assert "--json would overwrite the seqinfo.ini of SEQ" in one_line_error(code, err)


def test_run_results_onto_its_detections_file(capsys, tmp_path: Path, cache: Path) -> None:
    """Yesterday's results fed back as detections, into the same folder: the results would replace them."""
    sequence = tmp_path / "seq"
    sequence.mkdir()
    (sequence / "seqinfo.ini").write_text(
        "[Sequence]\nname=seq\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=64\nimHeight=48\nimExt=.jpg\n"
    )
    out = tmp_path / "out"
    out.mkdir()
    detections = out / "seq.txt"
    detections.write_text("".join(f"{f},-1,10,5,12,30,0.9,-1,-1,-1\n" for f in (1, 2, 3)))
    before = detections.read_bytes()
    code, _, err = run_cli(capsys, "run", sequence, "--preset", "ocsort", "--detections", detections,
                           "--no-record", "--out", out, "--no-progress")  # fmt: skip
    assert one_line_error(code, err) == (
        f"{detections}: the results file would overwrite the --detections input, an input of this command; "
        "choose another file"
    )
    assert unchanged(detections, before) and sorted(p.name for p in out.iterdir()) == ["seq.txt"]


# --- item 3: names that say what made the output --------------------------------------------------------
def test_runs_that_differ_never_share_a_name(capsys, tmp_path: Path, cache: Path, monkeypatch) -> None:
    """The issue's cases: the same sequence with other perception, and `--no-record --frames 10` beside a
    full-length recording, had replaced the results file while the recording beside it stayed."""
    monkeypatch.chdir(tmp_path)
    runs = {
        "full": ("--frames", "4", "--record", "light"),
        "fewer frames": ("--frames", "3", "--no-record"),
        "other depth": ("--frames", "4", "--depth", "synthetic-mono", "--no-record"),
    }
    for flags in runs.values():
        code, _, err = run_cli(capsys, "run", "demo", *flags, "--no-progress")
        assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "recordings").iterdir()) == [
        "demo__grasptrack__depth-synthetic-mono_frames-4.txt",
        "demo__grasptrack__frames-3.txt",
        "demo__grasptrack__frames-4.rrd",
        "demo__grasptrack__frames-4.txt",
    ]
    recording = open_recording(tmp_path / "recordings" / "demo__grasptrack__frames-4.rrd")
    assert recording.frames.tolist() == [1, 2, 3, 4]


def test_a_results_file_and_the_recording_of_its_name_are_one_runs(
    capsys, tmp_path: Path, cache: Path
) -> None:
    """A run without a recording writes results that an earlier recording of the same name no longer
    matches (it may have stopped early): that recording goes, and the run says so."""
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", "demo", "--frames", "3", "--record", "light", "--out", out,
                           "--no-progress")  # fmt: skip
    assert code == 0, err
    recording = out / "demo__grasptrack__frames-3.rrd"
    assert recording.is_file()
    code, _, err = run_cli(
        capsys, "run", "demo", "--frames", "3", "--no-record", "--out", out, "--no-progress"
    )
    assert code == 0, err
    assert f"removed {recording}: an earlier run's recording" in " ".join(err.split())
    assert sorted(p.name for p in out.iterdir()) == ["demo.txt"]


def test_a_study_of_other_sequences_does_not_overwrite_the_first(capsys, tmp_path: Path, cache: Path) -> None:
    """The README's recipe ran the study on TUD-Campus, then on TUD-Stadtmitte, into one overview.csv."""
    out = tmp_path / "ablations"
    for scene in ("demo", "crossing"):
        code, _, err = run_cli(capsys, "ablate", scene, "--study", "projection", "--frames", "3", "--workers",
                               "1", "--out", out, "--no-progress")  # fmt: skip
        assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == [
        f"{scene}__frames-3__projection.{ext}" for scene in ("crossing", "demo") for ext in ("csv", "png")
    ]
