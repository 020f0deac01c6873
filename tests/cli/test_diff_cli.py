"""`grasp-viewer diff`: end to end on the demo scenario and on two recordings; the table, the JSON and the
report say the same; bad input is one line and exit code 2."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.reader import open_recording
from grasp_viewer.triage.model import CAUSE_CODES, CAUSES
from tests.helpers.cli import run_cli
from tests.helpers.console_tables import cell_text, table_rows
from tests.helpers.counterfactuals import check_counterfactuals
from tests.helpers.report_html import parse
from tests.helpers.turnback import RUNS, record_scene, scene_comparison, traced_scene
from tracker.counterfactual import VERDICTS

DEMO_FRAMES = 30
RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(autouse=True)
def wide_terminal(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Tables unwrapped (rich reads the width from COLUMNS), and a private perception cache."""
    monkeypatch.setenv("COLUMNS", "250")
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))


def only_in_printed(out: str) -> list[list[str]]:
    """The (run, frame, GT id, "prev -> new") of each printed block of an event only one run makes."""
    flat = " ".join(out.split())  # headlines may wrap at the terminal width
    found = re.findall(r"(\S+), frame (\d+): GT (\d+) went from track (\d+) to track (\d+) ", flat)
    return [[run, frame, gt, f"{prev} -> {new}"] for run, frame, gt, prev, new in found]


def check_outputs_agree(out: str, payload: dict, report: Path) -> None:
    """The summary table, the per-run event tables, the only-in table, the JSON and the report agree."""
    summary = {row[0]: row for row in table_rows(out, "ID switches on")}
    parsed = parse(report.read_text())
    for name, run in payload["runs"].items():
        only = payload["only_in"][name]
        assert summary[name][1:3] == [str(run["idsw"]), str(len(only))]
        assert parsed.counts[("idsw", name)] == str(run["idsw"]) and parsed.counts[("only", name)] == str(
            len(only)
        )
        events = [
            [str(e[k]) for k in ("frame", "decision_frame", "gt_id", "prev_track_id", "new_track_id")]
            for e in run["events"]
        ]
        if events:
            assert [row[:5] for row in table_rows(out, f"ID switches of {name}")] == events
        else:
            assert f"{name}: no ID switches" in out
        rows = [r for r in parsed.events if r["data-run"] == name]
        keys = ("data-frame", "data-decided", "data-gt", "data-prev", "data-new")
        assert [[r[k] for k in keys] for r in rows] == events
        assert {e["frame"] for e in only} <= {e["frame"] for e in run["events"]}
    only_rows = [
        [e["run"], str(e["frame"]), str(e["gt_id"]), f"{e['prev_track_id']} -> {e['new_track_id']}"]
        for name in payload["only_in"]
        for e in payload["only_in"][name]
    ]
    if only_rows:
        assert only_in_printed(out) == only_rows
    assert len(parsed.cards) == len(only_rows)


def test_diff_demo_end_to_end(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_dir, json_path = tmp_path / "out", tmp_path / "diff.json"
    code, out, err = run_cli(
        capsys,
        "diff",
        "demo",
        "--frames",
        DEMO_FRAMES,
        "--out",
        out_dir,
        "--json",
        json_path,
        "--no-progress",
    )
    assert code == 0, err
    payload = json.loads(json_path.read_text())
    assert (
        set(payload["runs"]) == set(RUNS) and payload["has_gt"] and payload["frames_compared"] == DEMO_FRAMES
    )
    assert payload["config_differences"] == {"association": {"iou2d": "iou2d", "voxel": "voxel"}}
    for run in payload["runs"].values():
        assert run["idsw"] == len(run["events"])
        for event in run["events"]:
            assert {"frame", "gt_id", "prev_track_id", "new_track_id", "chosen", "divergence_frame"} <= set(
                event
            )
    # The voxel run's depth-quality figures sit next to the ID-switch tables (the 2D run has none).
    quality = payload["runs"]["voxel"]["depth_quality"]
    assert payload["runs"]["iou2d"]["depth_quality"] is None and quality["detections"] > 0
    assert f"voxel depth quality: empty clouds {quality['empty_detections']} of {quality['detections']}" in (
        " ".join(out.split())
    )
    report = out_dir / f"demo__frames-{DEMO_FRAMES}__diff.html"  # named by the frames it compared
    check_outputs_agree(out, payload, report)
    check_counterfactuals(payload, out)
    recording = out_dir / f"demo__frames-{DEMO_FRAMES}__diff.rrd"
    assert f"recording {recording}" in out and f"report    {report}" in out
    verified = subprocess.run([str(RERUN), "rrd", "verify", str(recording)], capture_output=True, check=False)
    assert verified.returncode == 0, verified.stderr
    for name in RUNS:
        rec = open_recording(recording, run=name)
        assert rec.properties.config["association"] == name and len(rec.frames) == DEMO_FRAMES
        assert rec.properties.run["run"] == name and rec.logged_property("metrics") is not None
        assert rec.rgb(DEMO_FRAMES) is not None and "voxel_iou" in rec.stage(DEMO_FRAMES, "high").cues
    assert not [p for p in out_dir.iterdir() if p.name.startswith(".")], "scratch recordings left behind"


def test_without_a_recording_the_report_says_why_it_has_no_images(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_cli(
        capsys, "diff", "demo", "--frames", 6, "--record", "off", "--out", tmp_path, "--no-progress"
    )
    assert code == 0, err
    assert not list(tmp_path.glob("*.rrd"))
    text = (tmp_path / "demo__frames-6__diff.html").read_text()
    assert not parse(text).images and "no images: --record off writes no recording" in text


def test_diff_of_two_recordings(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    paths = [record_scene(traced_scene()[name], tmp_path / f"turnback__{name}.rrd") for name in RUNS]
    json_path = tmp_path / "diff.json"
    code, out, err = run_cli(capsys, "diff", *paths, "--json", json_path)
    assert code == 0, err
    payload = json.loads(json_path.read_text())
    # Read back from the recordings, the voxel run keeps its depth-quality figures.
    assert payload["runs"]["voxel"]["depth_quality"]["pairs"] > 0
    traced = scene_comparison()
    for name in RUNS:
        assert [(e["frame"], e["gt_id"]) for e in payload["only_in"][name]] == [
            e.key for e in traced.only_in[name]
        ]
    report = tmp_path / "turnback__iou2d__vs__turnback__voxel.html"
    check_outputs_agree(out, payload, report)
    assert parse(report.read_text()).images


def test_without_gt_the_table_lists_where_the_assignments_diverge(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    paths = [
        record_scene(traced_scene()[name], tmp_path / f"{name}.rrd", mode="light", evaluated=False)
        for name in RUNS
    ]
    json_path = tmp_path / "diff.json"
    code, out, err = run_cli(capsys, "diff", *paths, "--json", json_path)
    assert code == 0, err
    payload = json.loads(json_path.read_text())
    assert not payload["has_gt"] and all(run["idsw"] is None for run in payload["runs"].values())
    assert payload["divergences"], "the scene's runs diverge"
    rows = table_rows(out, "where the assignments diverge")
    assert rows == [
        [str(d["first_frame"]), str(d["last_frame"]), str(d["frames"])]
        + [str(d["track_ids"][n]) if d["track_ids"][n] >= 0 else "none" for n in RUNS]
        for d in payload["divergences"]
    ]
    assert "no images" in (tmp_path / "iou2d__vs__voxel.html").read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("no-such-scenario",), "no-such-scenario: no such folder or file, and not a scenario"),
        (("demo", "--association", "iou2d"), "leave out --association"),
        (("demo", "crossing"), "one sequence or two recordings"),
        (("demo", "--record", "heavy"), "--record must be one of"),
    ],
)
def test_bad_arguments_are_one_line(
    capsys: pytest.CaptureFixture[str], args: tuple[str, ...], message: str
) -> None:
    code, _, err = run_cli(capsys, "diff", *args, "--no-progress")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_corrupt_or_mismatched_recordings_are_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    good = record_scene(traced_scene()["voxel"], tmp_path / "good.rrd", mode="light")
    corrupt = tmp_path / "corrupt.rrd"
    corrupt.write_bytes(b"RRF2" + b"\x00garbage" * 64)
    other = record_scene(traced_scene()["iou2d"], tmp_path / "other.rrd", mode="light", name="elsewhere")
    for first, second, message in (
        (good, corrupt, "corrupt.rrd"),
        (good, tmp_path / "missing.rrd", "no such recording file"),
        (good, other, "record different sequences"),
    ):
        code, _, err = run_cli(capsys, "diff", first, second)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_a_mask_iou_run_is_recorded_and_diffable(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """`run --association mask_iou` records its own matrix in every stage, decided by it, and `diff` of its
    recording with a voxel run's compares them pair by pair: mask IoU and voxel IoU in each, the cue
    values of each switch read back."""
    base = ("run", "demo", "--frames", DEMO_FRAMES, "--record", "light", "--no-progress")
    for name, flags in (("mask", ("--association", "mask_iou")), ("voxel", ())):
        code, _, err = run_cli(capsys, *base, "--out", tmp_path / name, *flags)
        assert code == 0, err
    mask_rrd = next((tmp_path / "mask").glob("*.rrd"))
    voxel_rrd = next((tmp_path / "voxel").glob("*.rrd"))
    recording = open_recording(mask_rrd)
    stage = recording.stage(int(recording.frames[10]), "high")
    assert stage is not None and stage.geometric_cue == "mask_iou"
    assert {"iou2d", "mask_iou", "voxel_iou"} <= set(stage.cues)
    np.testing.assert_array_equal(stage.gate, stage.cues["mask_iou"] >= 0.3)
    json_path = tmp_path / "diff.json"
    code, _, err = run_cli(capsys, "diff", mask_rrd, voxel_rrd, "--json", json_path, "--out", tmp_path)
    assert code == 0, err
    payload = json.loads(json_path.read_text())
    configs = {name: run["config"]["association"] for name, run in payload["runs"].items()}
    assert sorted(configs.values()) == ["mask_iou", "voxel"]
    assert payload["config_differences"]["association"] is not None
    assert all(run["stages"]["high"]["pairs"] > 0 for run in payload["runs"].values())


@pytest.mark.parametrize("scenario", ["demo", "crossing"])
def test_every_switch_has_a_verdict_per_cue_and_the_console_fits_80_columns(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path, scenario: str
) -> None:
    """Whole scenarios: each switch's verdicts, its own cue's `same`, and the counts printed and in the
    JSON add up; at 80 columns no line is longer and no cell is cut; --wide spells causes out."""
    monkeypatch.setenv("COLUMNS", "80")
    json_path = tmp_path / "diff.json"
    base = ("diff", scenario, "--record", "off", "--out", tmp_path, "--json", json_path, "--no-progress")
    code, out, err = run_cli(capsys, *base)
    assert code == 0, err
    payload = json.loads(json_path.read_text())
    assert check_counterfactuals(payload, out) > 0, f"no ID switch on {scenario}: nothing checked"
    assert max(len(line) for line in out.splitlines()) <= 80
    assert "…" not in out, next(line for line in out.splitlines() if "…" in line)
    # The causes table is the legend of the codes: each row's first cell, wrapped or not, in full.
    causes = {e["cause"]["cause"] for run in payload["runs"].values() for e in run["events"]}
    legend = cell_text(out, "causes of the ID switches", 0)
    for cause in causes:
        assert f"{CAUSE_CODES[cause]}: {CAUSES[cause]}" in legend
    code, wide, err = run_cli(capsys, *base, "--wide")
    assert code == 0, err
    switching = [run for run in RUNS if payload["runs"][run]["idsw"]]
    rows = [row for run in switching for row in table_rows(wide, f"ID switches of {run}")]
    assert {row[8] for row in rows} == {CAUSES[c] for c in causes}
    assert {row[9] for row in rows} <= set(VERDICTS)
