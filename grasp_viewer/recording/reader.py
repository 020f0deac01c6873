"""Reading GRASPTrack recordings back: .rrd -> numpy. The only module that reads Rerun data.

Rerun's read API moves between versions (rerun-notes §5, §8), so everything version-specific stays
here, behind `open_recording(path) -> Recording`. It uses the base install only: `rr.chunk.RrdReader`
-> chunks -> pyarrow record batches (no `[catalog]` extra, no DataFusion). A complete file is read
through its footer manifest (`store()`), which picks one entity's chunks without touching the rest;
a file without a footer (the writer was killed) is read by a linear scan per query (`stream()`),
which is slower but recovers every frame the writer completed. Every query filters by entity and
component before any data is decoded, never collecting the whole store.

Per frame it answers in the tracker's own types (tracker.trace): DetectionTrace, StageTrace, TrackTrace,
TrackEvent, and `trace(frame)` puts them together as the FrameTrace the tracker produced, less the
clouds and voxels (points() and voxels() read those: display clouds in compact mode, none in light).
So whatever digests a run's traces digests a recording the same way. A query for something the
recording does not hold at that frame (light mode has no images or clouds; a stage that did not run)
returns None.

A side-by-side recording (grasp-viewer diff) holds several runs, each under /runs/<name>; a Recording
reads one of them (`open_recording(path, run=name)`, the first by default) exactly as it reads a
single-run file: every query is prefixed with the run's root.
"""

from __future__ import annotations

import dataclasses
import io
import json
import typing
import warnings
from collections.abc import Collection, Iterator, Sequence
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import rerun as rr
from PIL import Image

from grasp_viewer.recording.chunks import ChunkCursor, EntityTable, image_of, list_values
from grasp_viewer.recording.layout import (
    APPLICATION_ID,
    CLOUD_STATS,
    DEPTH,
    DETECTIONS,
    EVENTS,
    MASKS,
    PROPERTIES,
    READ_LAYOUTS,
    RGB,
    SUMMARY,
    TOOL,
    TRACK_BOXES,
    association_path,
    kf_path,
    run_root,
    track_path,
)
from grasp_viewer.recording.recorded import (
    Ellipsoid,
    RecordedEvent,
    RecordingProperties,
    ResultRow,
    TrackSeries,
    TrackSpan,
)
from tracker.cloud_stats import CloudStats
from tracker.errors import InputError, first_line
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.metrics import IdSwitchEvent
from tracker.trace import DetectionTrace, EventKind, FrameTrace, StageName, StageTrace, TrackEvent, TrackTrace

STAGE_NAMES: dict[str, StageName] = {name: name for name in typing.get_args(StageName)}
TRACKER_EVENT_KINDS: dict[str, EventKind] = {kind: kind for kind in typing.get_args(EventKind)}
"""The events the tracker traces (the recording adds id_switch, against ground truth), by their names."""


class Recording:
    """A GRASPTrack recording opened for reading; see the module docstring for the access model."""

    def __init__(
        self,
        path: Path,
        reader: rr.chunk.RrdReader,
        store: rr.chunk.LazyStore | None,
        run: str | None = None,
        runs: tuple[str, ...] = (),
        recording_id: str = "",
    ) -> None:
        self.path = path
        self.recording_id = recording_id
        """The file's Rerun recording id (the segment id when a catalog server serves it)."""
        self.run = run
        """The run this Recording reads in a side-by-side recording (None in a single-run file)."""
        self.runs = runs
        """Every run of a side-by-side recording (empty for a single-run file)."""
        self._root = "" if run is None else run_root(run)
        self._reader = reader
        self._store = store
        self._tables: dict[tuple[str, tuple[str, ...]], EntityTable] = {}
        self._cursors: dict[tuple[str, tuple[str, ...]], ChunkCursor] = {}
        self._series: dict[int, TrackSeries | None] = {}

    # --- access -------------------------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """Whether the file has its footer (the writer closed it)."""
        return self._store is not None

    @property
    def notice(self) -> str | None:
        """A one-line warning for people when the recording is not a complete run, else None."""
        status = self.properties.status
        if not self.complete:
            # A kill, or a disk that filled up, ends the file without its footer, perhaps inside a
            # message (which Rerun skips); the frames whose rows were all sent before it are read.
            return (
                f"{self.path}: no footer (the writing process was killed or its disk filled up); "
                f"read the {len(self.frames)} frames it completed by a linear scan"
            )
        if status != "complete":
            return f"{self.path}: the run was {status} after {len(self.frames)} frames"
        return None

    def _chunks(
        self, content: str, components: Sequence[str] | None, static: bool, linear: bool = False
    ) -> Iterator[rr.chunk.Chunk]:
        """The chunks of an entity, from the store (its manifest finds them at once) or, when `linear` or
        when there is no footer, by a pass over the file."""
        stream = self._store.stream() if self._store is not None and not linear else self._reader.stream()
        try:
            yield from stream.filter(content=self._root + content, is_static=static, components=components)
        except (RuntimeError, ValueError) as error:
            raise InputError(f"{self.path}: corrupt recording ({first_line(error)})") from None

    def _table(self, entity: str, components: Sequence[str]) -> EntityTable:
        """The small per-frame tables (boxes, matrices, events, KF) are read once and kept."""
        key = (entity, tuple(components))
        if key not in self._tables:
            batches = [c.to_record_batch() for c in self._chunks(entity, components, static=False)]
            self._tables[key] = EntityTable(batches)
        return self._tables[key]

    def _cell_at(
        self, entity: str, components: Sequence[str], frame: int, raw: bool = False
    ) -> dict[str, pa.Scalar] | None:
        """The components of the first row at `frame` (for big data: images, depth, masks).

        `raw` images (masks, depth stored raw) are read by a pass over the file, not from the store: the
        store's stream reads ahead a fixed amount of the file, and a raw 1080p mask is 31 KiB on disk
        (LZ4) but 4 MiB in memory, so that read-ahead held about 200 frames of masks (0.9 GB) at once.

        A cursor per entity goes on through the chunks from where the last look-up stopped and keeps the
        last few chunks it read, so frames asked for in order (a report's switches, replay) cost one pass
        over the recording, not one pass each; a frame it cannot find ahead is looked for from the start.
        """
        key = (entity, tuple(components))
        cursor = self._cursors.get(key)
        if cursor is not None:
            found = cursor.find(frame)
            if found is not None:
                return found
        chunks = self._chunks(entity, components, static=False, linear=raw)
        cursor = self._cursors[key] = ChunkCursor(chunks, components)
        return cursor.find(frame)

    # --- recording-level ----------------------------------------------------------------------------
    @cached_property
    def _raw_properties(self) -> dict[str, dict[str, Any]]:
        props: dict[str, dict[str, Any]] = {}
        for chunk in self._chunks(f"{PROPERTIES}/**", None, static=True):
            batch = chunk.to_record_batch()
            name = chunk.entity_path.removeprefix(f"{self._root}{PROPERTIES}/")
            fields = props.setdefault(name, {})
            for column in batch.schema.names:
                if not pa.types.is_list(batch.schema.field(column).type):
                    continue  # the row id
                values = batch.column(column)[batch.num_rows - 1].values
                if values is not None and len(values) == 1:
                    fields[column] = values[0].as_py()
        return props

    @cached_property
    def properties(self) -> RecordingProperties:
        own = self._raw_properties.get("grasp_viewer", {})
        sequence = json.loads(own["sequence_json"])
        source = sequence.pop("source", "")
        camera = json.loads(own["camera_json"])
        end = self._raw_properties.get("end", {})
        return RecordingProperties(
            config=json.loads(own["config_json"]),
            sequence=SequenceInfo(**sequence),
            source=source,
            camera=None if camera is None else Camera(**camera),
            mode=own["mode"],
            depth_unit=own["depth_unit"],
            voxel_size=float(own["voxel_size"]),
            versions=self._raw_properties.get("versions", {}),
            run=self.logged_property("run") or {},
            status=end.get("status", "complete" if self.complete else "killed"),
        )

    def logged_property(self, name: str) -> dict[str, Any] | None:
        """A property the writer added with log_property (e.g. "run", "metrics"), exactly as given."""
        fields = self._raw_properties.get(name)
        return None if fields is None or "json" not in fields else json.loads(fields["json"])

    def cloud_stats(self, frame: int) -> CloudStats | None:
        """The frame's depth-quality figures (None for a frame, or a run, whose association used no
        clouds)."""
        counts = [f.name for f in dataclasses.fields(CloudStats) if f.name != "occupied_voxels"]
        table = self._table(CLOUD_STATS, [*counts, "occupied_voxels"])
        row = table.row(frame)
        if row is None:
            return None
        occupied = tuple(int(v) for v in table.values("occupied_voxels", row, np.int64))
        return CloudStats(*(int(table.scalar(name, row)) for name in counts), occupied_voxels=occupied)

    @cached_property
    def _summary(self) -> EntityTable:
        return self._table(SUMMARY, ["track_ids", "stages", "tracker_frame", "voxel_size"])

    @property
    def frames(self) -> np.ndarray:
        """The frame numbers recorded, ascending."""
        return self._summary.frames.copy()

    @cached_property
    def tracks(self) -> list[TrackSpan]:
        """Every track that lived in the recording, by id, with its first and last live frame."""
        ids, lengths = self._summary.flat("track_ids", np.int64)
        if ids.size == 0:
            return []
        frames = np.repeat(self._summary.frames, lengths)
        order = np.lexsort((frames, ids))
        ids, frames = ids[order], frames[order]
        unique, first = np.unique(ids, return_index=True)
        last = np.append(first[1:], ids.size) - 1
        return [
            TrackSpan(int(t), int(frames[a]), int(frames[b]))
            for t, a, b in zip(unique, first, last, strict=True)
        ]

    def events(self, kinds: Collection[str] | None = None) -> list[RecordedEvent]:
        """Structured events in frame order (optionally only the given kinds)."""
        return [e for e in self._events if kinds is None or e.kind in kinds]

    @cached_property
    def _events(self) -> list[RecordedEvent]:
        names = ["kind", "track_id", "det_index", "gt_id", "prev_track_id", "prev_match_frame", "detail"]
        table = self._table(EVENTS, names)
        events = []
        for row, frame in enumerate(table.frames):
            columns = zip(
                table.strings("kind", row),
                *(table.values(name, row, np.int64) for name in names[1:-1]),
                table.strings("detail", row),
                strict=True,
            )
            events += [
                RecordedEvent(int(frame), k, int(t), int(d), int(g), int(p), int(m), s)
                for k, t, d, g, p, m, s in columns
            ]
        return events

    def id_switches(self) -> list[IdSwitchEvent] | None:
        """The run's identity switches against ground truth, as the evaluation gave them; None when the run
        was not evaluated (its sequence has no ground truth)."""
        if self.logged_property("metrics") is None:
            return None
        return [
            IdSwitchEvent(e.frame, e.gt_id, e.prev_track_id, e.track_id, e.prev_match_frame)
            for e in self.events(["id_switch"])
        ]

    @property
    def _outputs(self) -> EntityTable:
        return self._table(TRACK_BOXES, ["track_id", "box", "score", "det_index", "count"])

    def results(self) -> list[ResultRow]:
        """The reported tracks, frame by frame in the tracker's row order (the MOT results file)."""
        table = self._outputs
        ids, lengths = table.flat("track_id", np.int64)
        boxes, _ = table.flat("box", np.float64)
        scores, _ = table.flat("score", np.float64)
        frames = np.repeat(table.frames, lengths)
        boxes = boxes.reshape(-1, 4)
        return [
            ResultRow(int(f), int(i), boxes[k], float(scores[k]))
            for k, (f, i) in enumerate(zip(frames, ids, strict=True))
        ]

    # --- per frame ----------------------------------------------------------------------------------
    def stage_names(self, frame: int) -> list[str]:
        """The association stages that ran at a frame, in order."""
        row = self._summary.row(frame)
        return [] if row is None else self._summary.strings("stages", row)

    def stage(self, frame: int, name: str) -> StageTrace | None:
        """One stage at a frame: its candidate pairs, every cue matrix, the gate and the decisions."""
        stage_name = STAGE_NAMES.get(name)
        if stage_name is None:
            return None
        names = ["det_rows", "track_ids", "match_det_rows", "match_track_ids", "rejected_det_rows"]
        names += ["rejected_track_ids", "gate", "shortcut", "geometric_cue", "cues"]
        table = self._table(association_path(name, "matches"), names)
        row = table.row(frame)
        if row is None:
            return None
        rows = table.values("det_rows", row, np.int64)
        ids = table.values("track_ids", row, np.int64)

        def pairs(prefix: str) -> np.ndarray:
            det_rows = table.values(f"{prefix}_det_rows", row, np.int64)
            return np.stack([det_rows, table.values(f"{prefix}_track_ids", row, np.int64)], axis=1)

        cues = {cue: self._cue_matrix(frame, name, cue) for cue in table.strings("cues", row)}
        return StageTrace(
            name=stage_name,
            det_rows=rows,
            track_ids=ids,
            cues={cue: values for cue, values in cues.items() if values is not None},
            geometric_cue=str(table.scalar("geometric_cue", row)),
            gate=table.values("gate", row, bool).reshape(rows.size, ids.size),
            shortcut=bool(table.scalar("shortcut", row)),
            matches=pairs("match"),
            rejected=pairs("rejected"),
        )

    def _cue_matrix(self, frame: int, stage: str, cue: str) -> np.ndarray | None:
        """(R, C) float64: rows and columns are the stage's det_rows and track_ids."""
        table = self._table(association_path(stage, cue), ["Tensor:data"])
        row = table.row(frame)
        if row is None or "Tensor:data" not in table.table.column_names:
            return None
        tensor = table.table.column("Tensor:data")[row].values[0]
        shape = tensor["shape"].as_py()
        values = tensor["buffer"].value.values.to_numpy(zero_copy_only=False).reshape(shape)
        return values.astype(np.float64, copy=False)

    def detections(self, frame: int) -> DetectionTrace | None:
        """A frame's detections (no clouds or voxels: the recording keeps the tracks' clouds only)."""
        table = self._table(DETECTIONS, ["boxes", "tier", "depth", "occlusion", "occluder", "count"])
        row = table.row(frame)
        if row is None:
            return None
        return DetectionTrace(
            boxes=table.values("boxes", row, np.float64).reshape(-1, 5),
            tier=table.values("tier", row, np.int8),
            depth=table.values("depth", row, np.float64),
            occlusion=table.values("occlusion", row, np.float64),
            occluder=table.values("occluder", row, np.int64),
        )

    def outputs(self, frame: int) -> np.ndarray | None:
        """(M, 7) the tracks reported at a frame: x1, y1, x2, y2, track_id, score, det_index."""
        table = self._outputs
        row = table.row(frame)
        if row is None:
            return None
        boxes = table.values("box", row, np.float64).reshape(-1, 4)
        columns = [table.values(name, row, np.float64) for name in ("track_id", "score", "det_index")]
        return np.column_stack([boxes, columns[0], columns[1], columns[2]]).reshape(-1, 7)

    def trace(self, frame: int) -> FrameTrace | None:
        """The frame's FrameTrace as the tracker produced it, without clouds and voxels (module docstring);
        None for a frame the recording does not hold."""
        summary = self._summary.row(frame)
        detections = self.detections(frame)
        outputs = self.outputs(frame)
        if summary is None or detections is None or outputs is None:
            return None
        live = self._summary.values("track_ids", summary, np.int64).tolist()
        tracks = [self.track(frame, track_id) for track_id in live]
        stages = [self.stage(frame, name) for name in self.stage_names(frame)]
        events = [
            TrackEvent(TRACKER_EVENT_KINDS[e.kind], e.track_id, e.det_index, e.detail)
            for e in self._events_by_frame.get(frame, [])
            if e.kind in TRACKER_EVENT_KINDS
        ]
        return FrameTrace(
            frame_index=int(self._summary.scalar("tracker_frame", summary)),
            voxel_size=self._frame_voxel_size(summary),
            depth_unit=self.properties.depth_unit,
            clouds=self.cloud_stats(frame),
            detections=detections,
            tracks=[t for t in tracks if t is not None],
            stages=[s for s in stages if s is not None],
            events=events,
            outputs=outputs,
        )

    def _frame_voxel_size(self, summary_row: int) -> float:
        """The frame's voxel edge: from its summary row (recordings that choose it per frame keep it
        there), else the recording's fixed edge."""
        value = self._summary.scalar("voxel_size", summary_row)
        return self.properties.voxel_size if value is None else float(value)

    @cached_property
    def _events_by_frame(self) -> dict[int, list[RecordedEvent]]:
        by_frame: dict[int, list[RecordedEvent]] = {}
        for event in self._events:
            by_frame.setdefault(event.frame, []).append(event)
        return by_frame

    def track_series(self, track_id: int) -> TrackSeries | None:
        """A track's filter over its life, or None for a track the recording never held."""
        if track_id not in self._series:
            self._series[track_id] = self._read_series(track_id)
        return self._series[track_id]

    def _read_series(self, track_id: int) -> TrackSeries | None:
        vectors = ["state", "covariance", "posterior_state", "posterior_covariance"]
        vectors += ["predicted_box", "last_observation"]
        scalars = ["noise_scale", "occlusion", "age", "hit_streak", "time_since_update"]
        batches = [
            c.to_record_batch() for c in self._chunks(kf_path(track_id), vectors + scalars, static=False)
        ]
        table = EntityTable(batches)
        count = table.frames.size
        if count == 0:
            return None

        def column(name: str, dtype: type = np.float64) -> np.ndarray:
            return table.flat(name, dtype)[0].reshape(count, -1)

        state = column("state")
        dim = state.shape[1]
        return TrackSeries(
            track_id=track_id,
            frames=table.frames,
            state=state,
            covariance=column("covariance").reshape(count, dim, dim),
            posterior_state=column("posterior_state"),
            posterior_covariance=column("posterior_covariance").reshape(count, dim, dim),
            predicted_box=column("predicted_box"),
            last_observation=column("last_observation"),
            noise_scale=column("noise_scale").ravel(),
            occlusion=column("occlusion").ravel(),
            age=column("age", np.int64).ravel(),
            hit_streak=column("hit_streak", np.int64).ravel(),
            time_since_update=column("time_since_update", np.int64).ravel(),
        )

    def track(self, frame: int, track_id: int) -> TrackTrace | None:
        """A track at a frame as the stages saw it (see TrackSeries.at), or None where it did not live."""
        series = self.track_series(track_id)
        return None if series is None else series.at(frame)

    def points(self, frame: int, track_id: int) -> np.ndarray | None:
        """The track's camera-frame cloud (n, 3) float32 at a frame as recorded: every point (full mode) or
        its display cloud, every k-th point (compact mode, recording.compact); None in light mode."""
        cells = self._cell_at(f"{track_path(track_id)}/points", ["Points3D:positions"], frame)
        if cells is None:
            return None
        return list_values(cells["Points3D:positions"], np.float32).reshape(-1, 3)

    def voxels(self, frame: int, track_id: int) -> np.ndarray | None:
        """The track's occupied voxels (m, 3) int32 on the global grid (full mode)."""
        path = f"{track_path(track_id)}/voxels"
        cells = self._cell_at(path, ["Boxes3D:centers", "Boxes3D:half_sizes"], frame)
        if cells is None:
            return None
        centres = list_values(cells["Boxes3D:centers"], np.float64).reshape(-1, 3)
        if centres.size == 0:
            return np.empty((0, 3), np.int32)
        # The frame's edge is its one half size (x2); older recordings kept it as a static component.
        if "Boxes3D:half_sizes" in cells:
            size = 2.0 * list_values(cells["Boxes3D:half_sizes"], np.float64)[0]
        else:
            static = [c.to_record_batch() for c in self._chunks(path, ["Boxes3D:half_sizes"], static=True)]
            size = 2.0 * list_values(static[-1].column("Boxes3D:half_sizes")[0], np.float64)[0]
        # Centres are (ijk + 0.5) * size in float32: half a voxel from any border, so floor is exact.
        return np.floor(centres / size).astype(np.int32)

    def covariance(self, frame: int, track_id: int) -> Ellipsoid | None:
        names = ["Ellipsoids3D:centers", "Ellipsoids3D:half_sizes", "Ellipsoids3D:quaternions"]
        cells = self._cell_at(f"{track_path(track_id)}/covariance", names, frame)
        if cells is None or len(cells) < len(names):
            return None
        centre, half, rotation = (list_values(cells[n], np.float64) for n in names)
        if centre.size == 0:
            return None
        return Ellipsoid(centre, half, rotation)

    def rgb(self, frame: int) -> np.ndarray | None:
        """The frame's image (H, W, 3) uint8, decoded from the stored JPEG (full mode)."""
        cells = self._cell_at(RGB, ["EncodedImage:blob"], frame)
        if cells is None:
            return None
        blob = list_values(cells["EncodedImage:blob"], np.uint8)
        try:
            return np.asarray(Image.open(io.BytesIO(blob.tobytes())).convert("RGB"))
        except OSError as error:
            raise InputError(f"{self.path}: corrupt image at frame {frame} ({first_line(error)})") from None

    def depth(self, frame: int) -> np.ndarray | None:
        """The depth map (H, W) float32 in the recording's depth unit, NaN where invalid (full mode).

        Stored as uint16 (mm for metres, 1/256 for relative depth) on every stride-th pixel; here it
        is blown back up to full resolution by repeating each stored pixel (nearest neighbour).
        """
        own = self._raw_properties["grasp_viewer"]
        if own["depth_encoding"] == "png":
            cells = self._cell_at(DEPTH, ["EncodedDepthImage:blob"], frame)
            if cells is None:
                return None
            blob = list_values(cells["EncodedDepthImage:blob"], np.uint8)
            stored = cv2.imdecode(blob, cv2.IMREAD_UNCHANGED)
            if stored is None:
                raise InputError(f"{self.path}: corrupt depth image at frame {frame}")
        else:
            cells = self._cell_at(DEPTH, ["DepthImage:buffer", "DepthImage:format"], frame, raw=True)
            if cells is None:
                return None
            stored = image_of(cells["DepthImage:buffer"], cells["DepthImage:format"])
        metric = np.where(
            stored > 0, stored.astype(np.float32) / np.float32(own["depth_units_per_unit"]), np.nan
        )
        stride = int(own["depth_stride"])
        height, width = self.properties.sequence.height, self.properties.sequence.width
        return np.repeat(np.repeat(metric, stride, axis=0), stride, axis=1)[:height, :width]

    def masks(self, frame: int) -> np.ndarray | None:
        """The segmentation image (H, W) uint16: track ids, 0 background, 65535 unmatched (compact and full
        mode). A compact recording stores every mask_stride-th pixel; here each is repeated back to full
        size (nearest neighbour), as for the depth map."""
        names = ["SegmentationImage:buffer", "SegmentationImage:format"]
        cells = self._cell_at(MASKS, names, frame, raw=True)
        if cells is None:
            return None
        stored = image_of(cells[names[0]], cells[names[1]])
        stride = int(self._raw_properties["grasp_viewer"].get("mask_stride", 1))
        if stride == 1:
            return stored
        height, width = self.properties.sequence.height, self.properties.sequence.width
        return np.repeat(np.repeat(stored, stride, axis=0), stride, axis=1)[:height, :width]


def open_recording(
    path: Path | str, application_id: str = APPLICATION_ID, run: str | None = None
) -> Recording:
    """Open a recording written by RecordingWriter, or one run of a side-by-side recording (`run`, by
    default its first); anything else raises InputError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such recording file")
    with warnings.catch_warnings():
        # A footer-less file warns here; the Recording says so itself (`complete`, `notice`).
        warnings.simplefilter("ignore")
        try:
            reader = rr.chunk.RrdReader(path)
            entries = reader.recordings()
        except (RuntimeError, ValueError, OSError) as error:
            raise InputError(f"{path}: not a readable Rerun recording ({first_line(error)})") from None
        if not entries:
            raise InputError(f"{path}: holds no recording")
        if entries[0].application_id != application_id:
            raise InputError(
                f"{path}: a recording of application {entries[0].application_id!r}, not {application_id!r}"
            )
        try:
            store = reader.store()
        except (RuntimeError, ValueError):
            store = None  # no footer: the writer was killed; fall back to linear scans
    recording_id = str(entries[0].recording_id)
    recording = Recording(path, reader, store, recording_id=recording_id)
    _check_layout(recording)
    runs = tuple(json.loads(recording._raw_properties["grasp_viewer"].get("runs_json", "[]")))
    if not runs:
        if run is not None:
            raise InputError(f"{path}: holds a single run, not a side-by-side recording with run {run!r}")
        return recording
    chosen = runs[0] if run is None else run
    if chosen not in runs:
        raise InputError(
            f"{path}: no run {chosen!r} in this side-by-side recording (runs: {', '.join(runs)})"
        )
    recording = Recording(path, reader, store, run=chosen, runs=runs, recording_id=recording_id)
    _check_layout(recording)
    return recording


def _check_layout(recording: Recording) -> None:
    where = recording.path if recording.run is None else f"{recording.path} (run {recording.run})"
    own = recording._raw_properties.get("grasp_viewer", {})
    if own.get("tool") != TOOL:
        raise InputError(f"{where}: not written by {TOOL} (no {TOOL} recording properties)")
    if own.get("layout_version") not in READ_LAYOUTS:
        raise InputError(
            f"{where}: recording layout version {own.get('layout_version')} is not one this {TOOL} reads "
            f"({', '.join(map(str, sorted(READ_LAYOUTS)))}); use the {TOOL} version that wrote it"
        )
