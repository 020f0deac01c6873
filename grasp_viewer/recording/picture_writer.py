"""The cue pictures of cue_pictures.py written into a recording, beside the cue tensors, for the viewer's
2D views of the cost matrices (blueprint.py): under association_path(stage, PICTURE)

    <cue>/heat     Image (R + 1) x (C + 1), logged at once (small)
    <cue>/values   Points2D: each cell's value as its label (matrices up to LABELLED_CELLS pairs)
    axes           Points2D: the track ids over the columns, the detection rows beside the rows
    matched        Boxes2D: a green frame around each matched pair
    rejected       Boxes2D: a red frame around each pair the solver chose and the gate rejected

The last four are buffered rows (columns.py) whose colours and styles are static. Each cue tensor
also gets its fixed range (Tensor value_range), so that a tensor view colours it the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import rerun as rr

from grasp_viewer.recording.columns import ColumnBuffer
from grasp_viewer.recording.cue_pictures import cue_range, heat, stage_picture, value_labels
from grasp_viewer.recording.layout import FIRST_STAGE_CUES, PICTURE, association_path
from tracker.trace import StageTrace

CELL_HALF = 0.44
"""Half the side of a decision's frame, in cells (a cell is 1 x 1 in the picture)."""
_STYLES: dict[str, rr.AsComponents] = {
    "axes": rr.Points2D.from_fields(colors=[[210, 210, 210]], radii=[0.0], show_labels=True),
    "values": rr.Points2D.from_fields(colors=[[255, 255, 255]], radii=[0.0], show_labels=True),
    # Half sizes go with each row: Boxes2D draws as many boxes as it has half sizes.
    "matched": rr.Boxes2D.from_fields(colors=[[40, 230, 40]], radii=[0.05], show_labels=False),
    "rejected": rr.Boxes2D.from_fields(colors=[[245, 40, 40]], radii=[0.05], show_labels=False),
    "heat": rr.Image.from_fields(magnification_filter="Nearest"),
}


def picture_root(stage: str) -> str:
    return association_path(stage, PICTURE)


class PictureWriter:
    """Writes every stage's cue pictures for one RecordingWriter (its stream and its row buffer)."""

    def __init__(self, rec: rr.RecordingStream, buffer: ColumnBuffer, config: Mapping[str, Any]) -> None:
        self._rec = rec
        self._buffer = buffer
        self._ranges = {cue: cue_range(cue, config) for cue in FIRST_STAGE_CUES}
        self._styled: set[str] = set()

    def _styled_once(self, path: str, style: str) -> str:
        if path not in self._styled:
            self._rec.log(path, _STYLES[style], static=True)
            self._styled.add(path)
        return path

    def add(self, frame: int, stage: StageTrace) -> set[str]:
        """Log the stage's pictures at `frame`; the entity paths written (for the writer's clears)."""
        root = picture_root(stage.name)
        written: set[str] = set()
        if not stage.det_rows.size or not stage.track_ids.size:
            return written
        picture = stage_picture(stage)
        axes = self._styled_once(f"{root}/axes", "axes")
        self._buffer.add(
            axes,
            frame,
            {
                (rr.Points2D, "positions"): picture.axis_positions,
                (rr.Points2D, "labels"): picture.axis_labels,
            },
        )
        for name, centres in (("matched", picture.matched), ("rejected", picture.rejected)):
            path = self._styled_once(f"{root}/{name}", name)
            halves = np.full_like(centres, CELL_HALF)
            self._add_or_clear(
                path, frame, {(rr.Boxes2D, "centers"): centres, (rr.Boxes2D, "half_sizes"): halves}
            )
            written.add(path)
        written.add(axes)
        for cue, values in stage.cues.items():
            if cue not in self._ranges:
                continue
            tensor = association_path(stage.name, cue)
            if tensor not in self._styled:
                self._rec.log(tensor, rr.Tensor.from_fields(value_range=self._ranges[cue]), static=True)
                self._styled.add(tensor)
            path = self._styled_once(f"{root}/{cue}/heat", "heat")
            self._rec.log(path, rr.Image(heat(values, cue, self._ranges[cue])))
            written.add(path)
            labelled = value_labels(values, picture.below_gate)
            path = self._styled_once(f"{root}/{cue}/values", "values")
            positions, labels = labelled if labelled is not None else (np.empty((0, 2), np.float32), None)
            texts = {(rr.Points2D, "positions"): positions}
            # Rows of one entity carry the same components: a matrix too large for labels gets none.
            texts[(rr.Points2D, "labels")] = np.array([], dtype=object) if labels is None else labels
            self._add_or_clear(path, frame, texts)
            written.add(path)
        return written

    def _add_or_clear(self, path: str, frame: int, cells: dict) -> None:
        """Buffer a row, or clear the entity at this frame when the row is empty: Rerun drops the empty
        rows of a column, and the viewer would go on showing the last frame's boxes or labels."""
        if all(len(values) == 0 for values in cells.values()):
            self._rec.log(path, rr.Clear(recursive=False))
        else:
            self._buffer.add(path, frame, cells)
