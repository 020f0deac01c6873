"""Test-side readings of a recording that no command needs: the depth-quality plots' series, a stage's
cue matrices as the viewer's Markdown, and that Markdown parsed back into numbers."""

from __future__ import annotations

import numpy as np

from grasp_viewer.recording.layout import DEPTH_QUALITY, MATRIX_TABLE, association_path
from grasp_viewer.recording.matrix_text import BELOW_GATE
from grasp_viewer.recording.reader import Recording


def depth_quality_series(recording: Recording, quantity: str) -> tuple[np.ndarray, np.ndarray]:
    """(frames, values) of one DEPTH_QUALITY_PLOTS time series (empty for a 2D run)."""
    table = recording._table(f"{DEPTH_QUALITY}/{quantity}", ["Scalars:scalars"])
    values = [table.scalar("Scalars:scalars", row) for row in range(table.frames.size)]
    return table.frames.copy(), np.array(values, np.float64)


def matrix_table(recording: Recording, frame: int, stage: str) -> str | None:
    """A stage's cue matrices as the Markdown the viewer shows (matrix_text), None where not logged."""
    table = recording._table(association_path(stage, MATRIX_TABLE), ["TextDocument:text"])
    row = table.row(frame)
    return None if row is None else table.scalar("TextDocument:text", row)


def read_markdown(text: str) -> dict[str, tuple[list[int], list[int], np.ndarray]]:
    """Cue -> (detection rows, track ids, values) read back from stage_markdown's text (marks removed)."""
    tables: dict[str, tuple[list[int], list[int], np.ndarray]] = {}
    cue = ""
    tracks: list[int] = []
    rows: list[int] = []
    values: list[list[float]] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("**") and line.endswith("**") and "|" not in line:
            cue = line.strip("*")
        elif line.startswith("| det |"):
            tracks = [int(cell.strip()[1:]) for cell in line.strip("|").split("|")[1:]]
            rows, values = [], []
        elif line.startswith("| d"):
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            rows.append(int(cells[0][1:]))
            values.append([float(c.strip("*~").rstrip(BELOW_GATE).strip("*~")) for c in cells[1:]])
        elif not line and rows:
            tables[cue] = (rows, tracks, np.array(values))
            rows = []
    return tables
