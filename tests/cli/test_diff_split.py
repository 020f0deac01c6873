"""`grasp-viewer diff SPLIT_DIR` on a split of two synthetic scenes exported as MOT folders: each sequence's
report and recording, an index ranked by the ID-switch difference whose numbers are the sequences' own,
links that resolve, one-line errors before any run, and Ctrl-C keeping the finished sequences."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from grasp_viewer.triage.model import CAUSES, REASONS
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM, loaded_images
from tests.helpers.cli import run_cli
from tests.helpers.paused_run import start, wait_until_paused
from tests.helpers.report_html import parse, parse_index
from tests.helpers.split_scenes import DIFF_STEM, PERCEPTION, SCENES

pytestmark = pytest.mark.slow

FRAMES = 20
RUNS = ("iou2d", "voxel")


@pytest.fixture(scope="module")
def split(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("split") / "synthetic-train"
    for scene in SCENES:
        done = grasp_viewer("scenarios", "export", scene, folder, "--frames", FRAMES, "--no-progress")
        assert done.returncode == 0, done.stderr
    return folder


@pytest.fixture(scope="module")
def diffed(split: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The split diffed on the process pool: (output folder, stdout)."""
    out = tmp_path_factory.mktemp("split-out")
    done = grasp_viewer(
        "diff", split, "--out", out, "--workers", 2, "--no-progress", "--json", out / "index.json",
        *PERCEPTION, cache=tmp_path_factory.mktemp("cache"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return out, done.stdout


def grasp_viewer(*args: object, cache: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`grasp-viewer ARGS` in a process of its own (the pool's workers are its children)."""
    env = {**os.environ, "RERUN_ANALYTICS": "0", "COLUMNS": "160"}  # tables unwrapped
    if cache is not None:
        env["GRASP_CACHE_DIR"] = str(cache)
    command = [sys.executable, "-m", "grasp_viewer", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=600, check=False)


def test_every_sequence_has_its_report_and_recording_and_the_index_ranks_them(
    diffed: tuple[Path, str],
) -> None:
    out, stdout = diffed
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["index.json", "synthetic-train__diff-index.html"]
        + [f"{DIFF_STEM.format(s)}.{ext}" for s in SCENES for ext in ("html", "rrd")]
    )
    index = parse_index((out / "synthetic-train__diff-index.html").read_text())
    assert sorted(r["data-sequence"] for r in index.rows) == sorted(SCENES)
    # Each row's numbers are its sequence report's own.
    totals = dict.fromkeys(RUNS, 0)
    causes: dict[tuple[str, str], int] = {}
    differences = []
    for row in index.rows:
        report = parse((out / f"{DIFF_STEM.format(row['data-sequence'])}.html").read_text())
        idsw = {run: int(report.counts[("idsw", run)]) for run in RUNS}
        assert row["data-difference"] == f"{idsw['iou2d'] - idsw['voxel']:+d}"
        differences.append(abs(idsw["iou2d"] - idsw["voxel"]))
        for run in RUNS:
            totals[run] += idsw[run]
        for (kind, run), value in report.counts.items():
            if kind.startswith(("cause:", "fragment:")):
                causes[(kind, run)] = causes.get((kind, run), 0) + int(value)
    assert differences == sorted(differences, reverse=True)
    assert sum(totals.values()) > 0, "the split makes no ID switch: nothing is ranked or explained"
    assert {run: int(index.counts[("idsw", run)]) for run in RUNS} == totals
    shown = {k: int(v) for k, v in index.counts.items() if k[0].startswith(("cause:", "fragment:"))}
    assert {k: v for k, v in shown.items() if v} == {k: v for k, v in causes.items() if v}
    assert any(k[0].startswith("fragment:") and v for k, v in shown.items()), "no fragmentation counted"
    assert "causes over the split" in stdout and "causes of the fragmentations over the split" in stdout
    for kind, _ in causes:
        label = CAUSES.get(kind.removeprefix("cause:")) or REASONS[kind.removeprefix("fragment:")]
        assert label in stdout
    payload = json.loads((out / "index.json").read_text())
    assert [s["name"] for s in payload["sequences"]] == [r["data-sequence"] for r in index.rows]
    assert payload["unfinished"] == []


def test_every_link_of_the_index_resolves(diffed: tuple[Path, str]) -> None:
    out, _ = diffed
    index = parse_index((out / "synthetic-train__diff-index.html").read_text())
    assert len(index.links) == 2 * len(SCENES)  # a report and a recording per sequence
    for href in index.links:
        target = out / urllib.parse.unquote(href)
        assert "/" not in href and target.is_file(), href
    for row in index.rows:
        assert row["report"] == f"{DIFF_STEM.format(row['data-sequence'])}.html"
        assert row["recording"] == f"{DIFF_STEM.format(row['data-sequence'])}.rrd"


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_headless_chromium_loads_the_index_and_every_image_of_the_reports(
    diffed: tuple[Path, str], tmp_path: Path
) -> None:
    out, _ = diffed
    assert loaded_images(out / "synthetic-train__diff-index.html", tmp_path / "index") == (0, 0)
    shown = 0
    for scene in SCENES:
        report = out / f"{DIFF_STEM.format(scene)}.html"
        images, broken = loaded_images(report, tmp_path / scene)
        assert (images, broken) == (len(parse(report.read_text()).images), 0)
        shown += images
    assert shown > 0, "no report shows an image"


def test_the_split_gives_the_same_switches_as_diffing_a_sequence_alone(
    split: Path, diffed: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, _ = diffed
    alone = tmp_path / "crossing.json"
    code, _, err = run_cli(
        capsys, "diff", split / "crossing", "--out", tmp_path, "--record", "off", "--json", alone,
        "--no-progress", *PERCEPTION,
    )  # fmt: skip
    assert code == 0, err
    expected = {name: run["idsw"] for name, run in json.loads(alone.read_text())["runs"].items()}
    (row,) = [s for s in json.loads((out / "index.json").read_text())["sequences"] if s["name"] == "crossing"]
    assert row["idsw"] == expected


def test_outputs_in_the_way_are_refused_before_any_run(
    split: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    in_the_way = f"{DIFF_STEM.format('crossing')}.html"
    (out / in_the_way).mkdir(parents=True)
    code, _, err = run_cli(capsys, "diff", split, "--out", out, "--no-progress", *PERCEPTION)
    assert code == 2 and f"{in_the_way}: is a folder" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == [in_the_way]  # nothing ran, nothing left


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.mkdir(), "neither a sequence (seqinfo.ini) nor a split folder"),
        (lambda p: (p / "notes").mkdir(parents=True), "neither a sequence (seqinfo.ini) nor a split folder"),
    ],
    ids=["empty split", "no sequence in it"],
)
def test_a_folder_without_sequences_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make, message: str
) -> None:
    folder = tmp_path / "split"
    make(folder)
    code, _, err = run_cli(capsys, "diff", folder, "--out", tmp_path / "out", *PERCEPTION)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_serve_with_a_split_is_refused(
    split: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_cli(capsys, "diff", split, "--serve", "--out", tmp_path, *PERCEPTION)
    assert code == 2 and "--serve serves one sequence's report" in err


def test_ctrl_c_keeps_the_finished_sequences(split: Path, tmp_path: Path) -> None:
    """One after another (--workers 1): Ctrl-C while the second sequence's first run tracks its 3rd
    frame; the first sequence's outputs stay, the index lists it alone and names the other."""
    out = tmp_path / "out"
    updates_first = 2 * FRAMES  # both runs of the first sequence
    process = start(
        tmp_path / "cache", "tracking", updates_first + 3,
        "diff", split, "--out", out, "--workers", "1", "--no-progress", *PERCEPTION,
    )  # fmt: skip
    wait_until_paused(process)
    process.send_signal(signal.SIGINT)
    stdout, err = process.communicate(timeout=300)
    assert process.returncode == 130, err.decode()
    assert b"Traceback" not in err
    first, second = SCENES
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [
            f"{DIFF_STEM.format(first)}.html",
            f"{DIFF_STEM.format(first)}.rrd",
            "synthetic-train__diff-index.html",
        ]
    )  # no partial file, lock or scratch folder of the second
    index = parse_index((out / "synthetic-train__diff-index.html").read_text())
    assert [r["data-sequence"] for r in index.rows] == [first]
    assert second in index.unfinished
    assert f"not compared (interrupted): {second}" in stdout.decode()


def test_a_failing_sequence_is_listed_and_the_others_finish(split: Path, tmp_path: Path) -> None:
    """Issue 25, item 9: a zero-byte image in one sequence had aborted the split with a remote traceback
    and no index; now the other sequences finish, the index lists the failed one with its one-line reason,
    and the command exits 2, naming it."""
    broken = tmp_path / "synthetic-train"
    shutil.copytree(split, broken)
    image = broken / "approach" / "img1" / "000004.jpg"
    image.write_bytes(b"")
    out = tmp_path / "out"
    done = grasp_viewer(
        "diff", broken, "--out", out, "--workers", 2, "--no-progress", "--json", out / "index.json",
        *PERCEPTION, cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    reason = f"{image}: the image of frame 4 is empty (0 bytes)"
    assert done.stderr.splitlines() == [f"grasp-viewer: error: approach: {reason}"]
    payload = json.loads((out / "index.json").read_text())
    assert [s["name"] for s in payload["sequences"]] == ["crossing"]
    assert payload["failed"] == [{"name": "approach", "reason": reason}]
    index = parse_index((out / "synthetic-train__diff-index.html").read_text())
    assert [r["data-sequence"] for r in index.rows] == ["crossing"]
    assert f"{DIFF_STEM.format('crossing')}.html" in {p.name for p in out.iterdir()}
    assert not any(p.name.startswith(DIFF_STEM.format("approach")) for p in out.iterdir())


def test_an_exported_split_runs_on_its_own_depth_masks_and_camera(
    split: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 25, item 9: `auto` uses the sequence's own files; an exported scenario's depth/, masks/ and
    camera.txt were not picked up, so `diff DIR` of exported scenes failed, asking for --depth."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    # --reid none: an exported scene has no embeddings and a fresh machine no ReID model.
    code, _, err = run_cli(
        capsys, "diff", split, "--out", tmp_path / "out", "--workers", "1", "--record", "off",
        "--no-progress", "--reid", "none",
    )  # fmt: skip
    assert code == 0, err
    code, _, err = run_cli(capsys, "run", split / "crossing", "--frames", "3", "--record", "light", "--out",
                           tmp_path / "run", "--no-progress", "--reid", "none")  # fmt: skip
    assert code == 0, err
    (path,) = (tmp_path / "run").glob("*.rrd")
    used = open_recording(path).properties.run["perception"]
    assert used["depth"]["kind"] == "precomputed" and used["depth"]["folder"] == str(
        split / "crossing" / "depth"
    )
    assert used["masks"]["kind"] == "precomputed" and used["camera"]["kind"] == "ucmc"
