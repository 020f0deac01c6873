"""The cue matrices as text in the recording: read back, their numbers, rows, columns and marks are the
trace's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.matrix_text import BELOW_GATE, read_markdown, stage_markdown
from grasp_viewer.reader import open_recording
from tests.helpers.turnback import record_scene, traced_scene


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_scene(traced_scene()["voxel"], tmp_path_factory.mktemp("tables") / "t.rrd", mode="light")


def test_every_stage_table_read_back_holds_the_traces_numbers(recording: Path) -> None:
    rec = open_recording(recording)
    checked = 0
    for frame in traced_scene()["voxel"].frames:
        for stage in frame.trace.stages:
            text = rec.matrix_table(frame.index, stage.name)
            assert text is not None
            tables = read_markdown(text)
            assert set(tables) == {cue for cue, values in stage.cues.items() if values.size}
            for cue, (rows, tracks, values) in tables.items():
                assert rows == stage.det_rows.tolist() and tracks == stage.track_ids.tolist()
                np.testing.assert_allclose(values, stage.cues[cue], atol=5e-4)
                checked += values.size
    assert checked > 100


def test_matches_rejections_and_the_gate_are_marked() -> None:
    stage = next(
        s
        for f in traced_scene()["voxel"].frames
        for s in f.trace.stages
        if len(s.matches) and not s.gate.all()
    )
    text = stage_markdown(stage)
    lines = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| d")}
    det, track = stage.matches[0].tolist()
    column = stage.track_ids.tolist().index(track)
    cell = lines[f"d{det}"].strip().strip("|").split("|")[column + 1].strip()
    assert cell.startswith("**") and cell.endswith("**")
    assert text.count(BELOW_GATE) >= int((~stage.gate).sum()) * len(stage.cues)
