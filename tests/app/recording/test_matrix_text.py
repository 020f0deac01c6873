"""The cue matrices as text in the recording: read back, their numbers, rows, columns and marks are the
trace's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.matrix_text import BELOW_GATE, stage_markdown
from grasp_viewer.recording.reader import open_recording
from tests.helpers.recording_queries import matrix_table, read_markdown
from tests.helpers.turnback import record_scene, traced_scene
from tracker.trace import StageTrace


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_scene(traced_scene()["voxel"], tmp_path_factory.mktemp("tables") / "t.rrd", mode="light")


def test_every_stage_table_read_back_holds_the_traces_numbers(recording: Path) -> None:
    rec = open_recording(recording)
    checked = 0
    for frame in traced_scene()["voxel"].frames:
        for stage in frame.trace.stages:
            text = matrix_table(rec, frame.index, stage.name)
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


def cell_by_cell(stage: StageTrace) -> str:
    """stage_markdown's tables written out one cell at a time, as the module docstring defines them."""
    matched = {tuple(pair) for pair in stage.matches.tolist()}
    rejected = {tuple(pair) for pair in stage.rejected.tolist()}
    tables = []
    for cue, values in stage.cues.items():
        if not values.size:
            tables.append(f"**{cue}**\n\n(no pairs)")
            continue
        lines = [f"**{cue}**", "", "| det | " + " | ".join(f"t{t}" for t in stage.track_ids.tolist()) + " |"]
        lines.append("|---:|" + "---:|" * stage.track_ids.size)
        for i, det in enumerate(stage.det_rows.tolist()):
            cells = []
            for j, track in enumerate(stage.track_ids.tolist()):
                text = f"{values[i, j]:.3f}" + ("" if stage.gate[i, j] else BELOW_GATE)
                if (det, track) in matched:
                    text = f"**{text}**"
                elif (det, track) in rejected:
                    text = f"~~{text}~~"
                cells.append(text)
            lines.append(f"| d{det} | " + " | ".join(cells) + " |")
        tables.append("\n".join(lines))
    return "\n\n".join(tables) + "\n"


def body(text: str) -> str:
    """The tables, without the first line (the stage's summary sentence)."""
    return text.split("\n", 2)[2]


def test_the_tables_are_the_cells_formatted_one_by_one() -> None:
    stages = [s for f in traced_scene()["voxel"].frames for s in f.trace.stages]
    assert any(len(s.matches) and not s.gate.all() for s in stages)
    rng = np.random.default_rng(7)
    values = rng.normal(0.0, 3.0, (4, 5))
    values[0, :3] = [np.nan, np.inf, -np.inf]
    values[1, 1] = 0.0005  # halfway in decimal, not in binary: %.3f rounds the binary value
    values[2, 2] = -1e-9  # "-0.000"
    odd = StageTrace(
        name="high",
        det_rows=np.array([3, 0, 7, 2]),
        track_ids=np.array([11, 4, 9, 1, 30]),
        cues={"iou2d": values, "voxel_iou": values[::-1].copy(), "appearance": np.empty((4, 0))},
        geometric_cue="iou2d",
        gate=rng.random((4, 5)) > 0.5,
        shortcut=False,
        matches=np.array([[3, 4], [7, 9]]),
        rejected=np.array([[0, 30]]),
    )
    for stage in [*stages, odd]:
        assert body(stage_markdown(stage)) == cell_by_cell(stage)
