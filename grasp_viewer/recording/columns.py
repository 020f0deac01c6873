"""The writer's buffered rows and how they go out: the small per-frame entities of a recording (boxes, cue
matrices, decisions, events, the summary) and each track's filter values are kept as rows and sent as
columns (send_columns: one call per entity per flush instead of one rr.log per entity per frame, which
costs 0.1-0.3 ms each in the SDK's Python layer). ColumnBuffer.due() says when a flush is due.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from grasp_viewer.recording.arrow_tensor import tensor_column
from grasp_viewer.recording.layout import KF_PLOTS, SUMMARY, TIMELINE, kf_path, track_path
from tracker.trace import TrackTrace

FLUSH_FRAMES = 60
FLUSH_SECONDS = 1.0
SEND_SHARE = 0.1
"""Sending may take at most about this share of a run's time: a flush also waits 1 / SEND_SHARE times
as long as the last one took. A send costs about the same whatever the rows it carries (a call per
entity, and a crowd has hundreds of track entities), so at 150 people, where a send takes ~1 s, a
flush by FLUSH_SECONDS alone would send every other frame and triple the run's time."""
FLUSH_BYTES = 128 * 2**20
"""A flush is also due once the buffered rows' arrays hold this many bytes (full mode's clouds, ~10 MB a
frame at 150 people 1080p), so that the wait SEND_SHARE asks for cannot pile up clouds. A cue table's
text is held as a Python string and counted as its reference only: up to ~1 MB a stage at 150 people,
bounded by FLUSH_FRAMES."""


Cell = tuple[type | None, str]
"""A buffered component: (archetype class, field) or (None, name) for an AnyValues field."""


def columns_of(cell: Cell, values: list[np.ndarray]) -> list[rr.ComponentColumn]:
    """One component's buffered rows as a column, each row keeping its own length."""
    archetype, field = cell
    if archetype is rr.Tensor:
        return [tensor_column(values)]
    lengths = [len(v) for v in values]
    flat = np.concatenate(values)
    if flat.size == 0 and flat.dtype == object:
        return []  # no row has text (e.g. labels): nothing to type the column with, nothing to show
    if archetype is None:
        if flat.size == 0:
            return []  # AnyValues cannot type an empty column; the reader reads a missing one as empty
        # A pyarrow array skips the SDK's per-element Python conversion of numpy input.
        built = rr.AnyValues.columns(**{field: pa.array(flat)})
    else:
        built = archetype.columns(**{field: flat})
    return list(built.partition(lengths))


class ColumnBuffer:
    """Rows of the small per-frame entities, waiting to be sent with one send_columns per entity."""

    def __init__(self) -> None:
        self._rows: dict[tuple[str, str], tuple[list[int], dict[Cell, list[np.ndarray]]]] = {}
        self.frames = 0
        self.bytes = 0
        self.since = time.monotonic()
        self.last_send_seconds = 0.0
        """How long the last flush took (the writer's whole send, the tracks' entities included)."""

    def add(self, path: str, frame: int, cells: Mapping[Cell, np.ndarray], tag: str = "") -> None:
        """One row; every row of a (path, tag) must carry the same cells."""
        frames, columns = self._rows.setdefault((path, tag), ([], {}))
        frames.append(frame)
        for cell, value in cells.items():
            columns.setdefault(cell, []).append(value)
            self.bytes += value.nbytes

    def due(self) -> bool:
        waited = time.monotonic() - self.since
        return (
            self.frames >= FLUSH_FRAMES
            or self.bytes >= FLUSH_BYTES
            or waited >= max(FLUSH_SECONDS, self.last_send_seconds / SEND_SHARE)
        )

    def send(self, rec: rr.RecordingStream) -> None:
        # The summary goes last, so that a frame the reader lists had all its rows sent.
        for (path, _), (frames, columns) in sorted(
            self._rows.items(), key=lambda item: item[0][0] == SUMMARY
        ):
            built = [column for cell, values in columns.items() for column in columns_of(cell, values)]
            if built:
                rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, sequence=frames)], columns=built)
        self._rows.clear()
        self.frames = 0
        self.bytes = 0
        self.since = time.monotonic()


def boxes_cells(boxes: np.ndarray, class_ids: np.ndarray) -> dict[Cell, np.ndarray]:
    """Boxes2D components of x1, y1, x2, y2 boxes (centres and half sizes, as Boxes2D stores them);
    the labels ("track 7") come from the annotation context through the class ids."""
    return {
        (rr.Boxes2D, "centers"): (boxes[:, :2] + boxes[:, 2:4]) / 2.0,
        (rr.Boxes2D, "half_sizes"): (boxes[:, 2:4] - boxes[:, :2]) / 2.0,
        (rr.Boxes2D, "class_ids"): np.asarray(class_ids, np.uint16),
    }


def any_values(**fields: Any) -> dict[Cell, np.ndarray]:
    """AnyValues cells; scalars become one-element arrays (types stay fixed from the first row)."""
    return {(None, name): np.atleast_1d(np.asarray(value)) for name, value in fields.items()}


@dataclass
class TrackRow:
    """One frame of a track, kept until the next send: its filter and its ellipsoid (centre, half sizes,
    rotation), None where it has no camera-space form. The track is kept without its cloud (a full
    recording sent that already): at 150 people 1080p the clouds of one frame are ~10 MB, and a slow
    send (SEND_SHARE) leaves many frames between two sends."""

    frame: int
    track: TrackTrace
    ellipsoid: tuple[np.ndarray, np.ndarray, np.ndarray] | None


def send_track(rec: rr.RecordingStream, track_id: int, rows: list[TrackRow]) -> None:
    """One track's buffered frames as columns: KF values, plot series, covariance ellipsoid."""
    count = len(rows)
    tracks = [r.track for r in rows]
    dim = tracks[0].state.shape[0]
    index = [rr.TimeColumn(TIMELINE, sequence=[r.frame for r in rows])]
    states = np.array([t.state for t in tracks])
    covariances = np.array([t.covariance for t in tracks])
    deleted = np.full(dim, np.nan), np.full((dim, dim), np.nan)
    vectors = {
        "state": states,
        "covariance": covariances,
        "posterior_state": np.array(
            [deleted[0] if t.posterior_state is None else t.posterior_state for t in tracks]
        ),
        "posterior_covariance": np.array(
            [deleted[1] if t.posterior_covariance is None else t.posterior_covariance for t in tracks]
        ),
        "predicted_box": np.array([t.predicted_box for t in tracks], np.float64),
        "last_observation": np.array([t.last_observation for t in tracks], np.float64),
        "noise_scale": np.array([t.noise_scale for t in tracks], np.float64),
        "occlusion": np.array([t.occlusion for t in tracks], np.float64),
        "age": np.array([t.age for t in tracks], np.int64),
        "hit_streak": np.array([t.hit_streak for t in tracks], np.int64),
        "time_since_update": np.array([t.time_since_update for t in tracks], np.int64),
    }
    columns = []
    for name, values in vectors.items():
        flat = values.reshape(count, -1)
        built = rr.AnyValues.columns(**{name: pa.array(flat.reshape(-1))})
        columns += built.partition([flat.shape[1]] * count)
    rec.send_columns(kf_path(track_id), indexes=index, columns=columns)
    plots = {
        "position_sigma": np.sqrt((covariances[:, 0, 0] + covariances[:, 1, 1]) / 2.0),
        "noise_scale": vectors["noise_scale"],
    }
    if dim == 9:
        plots["depth"] = states[:, 4]
        plots["depth_sigma"] = np.sqrt(covariances[:, 4, 4])
    for quantity, values in plots.items():
        path = f"{KF_PLOTS}/{quantity}/{track_id}"
        rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values))
    shown = [r.ellipsoid for r in rows]
    if all(e is None for e in shown):
        return
    lengths = [0 if e is None else 1 for e in shown]
    parts = [np.array([e[k] for e in shown if e is not None]) for k in range(3)]
    columns = [
        *rr.Ellipsoids3D.columns(centers=parts[0]).partition(lengths),
        *rr.Ellipsoids3D.columns(half_sizes=parts[1]).partition(lengths),
        *rr.Ellipsoids3D.columns(quaternions=parts[2]).partition(lengths),
    ]
    rec.send_columns(f"{track_path(track_id)}/covariance", indexes=index, columns=columns)
