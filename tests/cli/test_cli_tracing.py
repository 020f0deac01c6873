"""Tracing (a recording, a diff) computes every cue on every candidate pair, the deciding cue's and the
others', yet never changes what the tracker does: a recorded run writes the very bytes an unrecorded one
does, whichever cue decides, on a crowded scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from grasp_viewer.recording.reader import open_recording
from tests.helpers.cli import run_cli

FRAMES = 50
"""Enough for OCR recoveries and low-score matches on crowd (its perception is the slow part)."""


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One perception cache for the three cues: the same depth and masks, computed once."""
    return tmp_path_factory.mktemp("cache")


@pytest.mark.parametrize("association", ["iou2d", "mask_iou", "voxel"])
def test_a_traced_run_writes_the_same_results_as_an_untraced_one(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    cache: Path,
    association: str,
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(cache))
    base = ("run", "crowd", "--frames", FRAMES, "--association", association, "--no-progress")
    code, _, err = run_cli(capsys, *base, "--no-record", "--out", tmp_path / "plain")
    assert code == 0, err
    code, _, err = run_cli(capsys, *base, "--record", "light", "--out", tmp_path / "traced")
    assert code == 0, err
    (plain,) = (tmp_path / "plain").glob("*.txt")
    (traced,) = (tmp_path / "traced").glob("*.txt")
    assert plain.read_bytes() == traced.read_bytes() and plain.stat().st_size > 0
    # The traced run did compute the cues its own did not need.
    (recording,) = (tmp_path / "traced").glob("*.rrd")
    rec = open_recording(recording)
    stage = rec.stage(int(rec.frames[FRAMES // 2]), "high")
    assert stage is not None and {"iou2d", "mask_iou", "voxel_iou"} <= set(stage.cues)
