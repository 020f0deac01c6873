"""RecordingWriter: FrameTrace -> Rerun .rrd. The only writer of a run's Rerun data.

The entities it writes are listed in layout.py.

Mask ids are track ids; the pixels of a detection matched to no track (and not starting one) are
UNMATCHED_DETECTION_ID. Masks are painted far to near, so a nearer object wins where masks overlap.
Modes: `compact` (the default) stores masks at the display width and display clouds (compact.py),
`full` every mask pixel and cloud point, `light` drops the images (rgb, depth, masks) and the clouds
and voxels; everything else is the same in all three.

Everything but the images (boxes, cue matrices, decisions, KF values and plots, ellipsoids, clouds,
voxels, events, summary) is buffered and sent as columns (columns.py). Buffers are flushed every
FLUSH_FRAMES frames, FLUSH_BYTES bytes or FLUSH_SECONDS seconds (longer when sending is slow: SEND_SHARE)
and on close, the summary last: a frame the reader lists had all its rows sent. A killed process
therefore loses up to that many frames (their images, logged at once, stay in the file but the frames
are not listed).

The file is written to `<path>.<pid>-<token>.partial`, a name of this process alone, created exclusively
(tracker.io.atomic), and renamed on close; so a concurrent writer of the same path never renames a file
this one is writing. A normal end and a stop (Ctrl-C's KeyboardInterrupt, or any other exception that is
not an Exception, such as a SystemExit raised for a SIGTERM, in the `with` block) publish it at `path`;
an error (an Exception: a missing image, a truncated video, a full disk) removes it, so nothing
half-written stays. A killed process leaves the partial file, footer-less, whose completed frames the
reader reads; it stays until a later writer publishes the same `path`, which removes the partial files
that dead writers left for it. recording_file() tells which recording a partial file was to become.

The side-by-side recording of `grasp-viewer diff` is put together from such files (side_by_side.py);
the geometry and colours drawn here come from scene_geometry.py, the images' encodings from images.py.
"""

from __future__ import annotations

import os
import time
import typing
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import rerun as rr

from grasp_viewer.recording.blueprint import default_blueprint
from grasp_viewer.recording.columns import (
    Cell,
    ColumnBuffer,
    TrackRow,
    any_values,
    boxes_cells,
    send_track,
)
from grasp_viewer.recording.compact import display_cloud, mask_stride, points_per_track
from grasp_viewer.recording.file_sink import abandon, flush
from grasp_viewer.recording.images import JPEG_QUALITY, DepthStorage, encode_depth, jpeg
from grasp_viewer.recording.layout import (
    APPLICATION_ID,
    CAMERA,
    CLOUD_STATS,
    DEPTH,
    DEPTH_CAMERA,
    DEPTH_QUALITY,
    DEPTH_STORAGE_SCALE,
    DETECTIONS,
    EVENTS,
    IMAGE,
    KF_PLOT_QUANTITIES,
    KF_PLOTS,
    LIGHT_TRACK_PARTS,
    MASKS,
    MATRIX_TABLE,
    PARTIAL_SUFFIX,
    PREDICTED,
    RGB,
    SUMMARY,
    TIMELINE,
    TRACK_BOXES,
    TRACK_PARTS,
    UNMATCHED_DETECTION_ID,
    WORLD,
    association_path,
    remove_stale_partials,
    track_path,
)
from grasp_viewer.recording.matrix_text import stage_markdown
from grasp_viewer.recording.picture_writer import PictureWriter
from grasp_viewer.recording.properties import StoredAs, log_property, log_recording_properties
from grasp_viewer.recording.scene_geometry import (
    camera_ellipsoids,
    paint_masks,
    strided_camera,
    track_colors,
)
from grasp_viewer.recording.track_lives import TrackLives, life_style
from grasp_viewer.support.interrupts import held_interrupts
from tracker.cloud_stats import CloudStats
from tracker.decisions import decisions
from tracker.depth_units import DepthUnit
from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.atomic import create_temporary
from tracker.io.mot import SequenceInfo
from tracker.masks import InstanceMask
from tracker.metrics import IdSwitchEvent
from tracker.trace import FrameTrace, StageTrace, TrackTrace
from tracker.voxels import voxel_indices

RecordMode = Literal["compact", "full", "light"]
CloseStatus = Literal["complete", "interrupted", "failed"]

_ANNOTATION_START_CAPACITY = 256
NO_CLOUD = np.empty((0, 3), np.float32)


def depth_quality_plots(stats: CloudStats) -> dict[str, float]:
    """A frame's DEPTH_QUALITY_PLOTS values (NaN where the frame has nothing to say)."""
    return {
        "median_voxels": stats.median_occupied_voxels,
        "degenerate_pairs": 100 * stats.degenerate_share,
        "depth_valid": 100 * stats.depth_validity,
        "empty_clouds": float(stats.empty_detections + stats.empty_tracks),
    }


class RecordingWriter:
    """Writes one tracker run as a .rrd recording; use as a context manager, log_frame once per frame."""

    def __init__(
        self,
        path: Path | str,
        *,
        sequence: SequenceInfo,
        config: Mapping[str, Any],
        camera: Camera | None = None,
        mode: RecordMode = "compact",
        source: str = "",
        depth_unit: DepthUnit = "m",
        recording_id: str | None = None,
        application_id: str = APPLICATION_ID,
        properties: Mapping[str, Any] | None = None,
        jpeg_quality: int = JPEG_QUALITY,
        depth_storage: DepthStorage = DepthStorage(),
        matrix_tables: bool = True,
    ) -> None:
        """config: TrackerConfig.to_dict(); properties: extra run metadata (preset, variant, git sha, ...),
        JSON-serialisable. recording_id defaults to the file stem (the segment id in multi-run queries).
        matrix_tables: each stage's cue matrices as text too (matrix_text; the benchmark turns it off to
        measure it)."""
        if mode not in typing.get_args(RecordMode):
            raise ValueError(f"recording mode must be compact, full or light, got {mode!r}")
        if depth_unit not in DEPTH_STORAGE_SCALE:
            raise ValueError(f"depth unit must be one of {sorted(DEPTH_STORAGE_SCALE)}, got {depth_unit!r}")
        self.path = Path(path)
        self.mode: RecordMode = mode
        self.sequence = sequence
        self.camera = camera
        self.depth_unit: DepthUnit = depth_unit
        self.jpeg_quality = jpeg_quality
        self.depth_storage = depth_storage
        self.matrix_tables = matrix_tables
        self.frames_logged = 0
        self._closed = False
        self._with_images = mode != "light"
        compact = mode == "compact"
        self._mask_stride = mask_stride(sequence.width) if compact else 1
        self._display_points = compact
        self._annotation_capacity = 0
        self._live_tracks: set[int] = set()
        self._seen_tracks: set[int] = set()
        self._association_paths: set[str] = set()
        self._buffer = ColumnBuffer()
        self._track_rows: dict[int, list[TrackRow]] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.partial_path, handle = create_temporary(self.path, suffix=PARTIAL_SUFFIX, hidden=False)
        os.close(handle)  # Rerun opens the file itself; the name is ours alone from here on
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id or self.path.stem)
        self._pictures = PictureWriter(self._rec, self._buffer, config)
        self._lives = TrackLives()
        try:
            blueprint = default_blueprint(with_images=self._with_images, config=config)
            # save() before any log: data logged without a sink would be buffered in RAM.
            self._rec.save(self.partial_path, default_blueprint=blueprint)
            stored = StoredAs(mode, depth_unit, depth_storage, jpeg_quality, self._mask_stride, compact)
            log_recording_properties(
                self._rec, sequence, camera, stored, config, source, dict(properties or {})
            )
            self._log_static_scene()
            # On disk before the first frame, so even a file whose writer is killed at once says what it is.
            flush(self._rec, self.partial_path)
        except BaseException:
            # Ctrl-C or an error before the first frame: a file with no frames helps nobody.
            abandon(self._rec)
            self.partial_path.unlink(missing_ok=True)
            raise

    # --- context manager ----------------------------------------------------------------------------
    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if kind is None:
            self.close()
        elif issubclass(kind, Exception):
            self.close(status="failed")
        else:
            self.close(status="interrupted")

    # --- static content -----------------------------------------------------------------------------
    def _log_static_scene(self) -> None:
        rec = self._rec
        self._grow_annotations(1)
        rec.log(WORLD, rr.ViewCoordinates.RDF, static=True)
        rec.log(CAMERA, rr.Transform3D(translation=[0.0, 0.0, 0.0]), static=True)
        # Per-entity constants go in once, as static components, instead of in every buffered row.
        rec.log(DETECTIONS, rr.Boxes2D.from_fields(show_labels=False), static=True)
        rec.log(PREDICTED, rr.Boxes2D.from_fields(show_labels=False), static=True)
        width, height = self.sequence.width, self.sequence.height
        if self.camera is None:
            return
        rec.log(
            IMAGE,
            rr.Pinhole(
                image_from_camera=self.camera.matrix, width=width, height=height, image_plane_distance=1.0
            ),
            static=True,
        )
        if self._with_images and self._mask_stride > 1:
            # The stored masks' pixel r covers full-size pixels [s r, s r + s): scaled by s they fit.
            scale = [float(self._mask_stride), float(self._mask_stride), 1.0]
            rec.log(MASKS, rr.Transform3D(scale=scale), static=True)
        if self._with_images:
            stride = self.depth_storage.stride(width)
            rec.log(
                DEPTH_CAMERA,
                rr.Pinhole(
                    image_from_camera=strided_camera(self.camera, stride).matrix,
                    width=len(range(0, width, stride)),
                    height=len(range(0, height, stride)),
                    image_plane_distance=1.0,
                ),
                static=True,
            )

    def _grow_annotations(self, track_id: int) -> None:
        """(Re)log the static annotation context so that it covers track_id (capacity doubles)."""
        if track_id < self._annotation_capacity:
            return
        if track_id >= UNMATCHED_DETECTION_ID:
            raise ValueError(f"track id {track_id} exceeds the uint16 mask id range of the recording")
        capacity = max(_ANNOTATION_START_CAPACITY, self._annotation_capacity)
        while capacity <= track_id:
            capacity *= 2
        capacity = min(capacity, UNMATCHED_DETECTION_ID)
        ids = np.arange(1, capacity)
        infos = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0, 0))]
        infos += [
            rr.AnnotationInfo(id=int(i), label=f"track {i}", color=tuple(int(c) for c in color))
            for i, color in zip(ids, track_colors(ids), strict=True)
        ]
        infos.append(rr.AnnotationInfo(id=UNMATCHED_DETECTION_ID, label="unmatched", color=(160, 160, 160)))
        self._rec.log("/", rr.AnnotationContext(infos), static=True)
        self._annotation_capacity = capacity

    def _first_sight(self, track_id: int) -> None:
        """Static per-track components: colours, styles, plot series names."""
        rec = self._rec
        base = track_path(track_id)
        if self._with_images:
            rec.log(
                f"{base}/points", rr.Points3D.from_fields(class_ids=[track_id], radii=[-1.5]), static=True
            )
            rec.log(
                f"{base}/voxels",
                rr.Boxes3D.from_fields(class_ids=[track_id], fill_mode="MajorWireframe"),
                static=True,
            )
        rec.log(
            f"{base}/covariance",
            rr.Ellipsoids3D.from_fields(class_ids=[track_id], fill_mode="MajorWireframe"),
            static=True,
        )
        rec.log(TrackLives.path(track_id), life_style(track_id), static=True)
        color = track_colors(np.array([track_id]))
        for quantity in KF_PLOT_QUANTITIES:
            path = f"{KF_PLOTS}/{quantity}/{track_id}"
            rec.log(path, rr.SeriesLines(names=[f"track {track_id}"], colors=color), static=True)

    # --- per frame ----------------------------------------------------------------------------------
    def log_frame(
        self,
        frame_index: int,
        trace: FrameTrace,
        *,
        image: np.ndarray | None = None,
        depth: np.ndarray | None = None,
        masks: Sequence[InstanceMask] | None = None,
    ) -> None:
        """Log one tracker step. frame_index: the sequence's frame number (the `frame` timeline).

        image: (H, W, 3) uint8 RGB; depth: (H, W) in the recording's depth unit; masks: the
        detections' instance masks (FrameInputs.masks); all three are ignored in light mode.
        """
        if self._closed:
            raise RuntimeError(f"{self.path}: recording already closed")
        self._rec.set_time(TIMELINE, sequence=frame_index)
        live = [t.track_id for t in trace.tracks]
        self._grow_annotations(max([*live, *trace.outputs[:, 4].astype(np.int64), 0]))
        for track_id in live:
            if track_id not in self._seen_tracks:
                self._seen_tracks.add(track_id)
                self._first_sight(track_id)
        det_ids = decisions(trace).track_ids
        if self._with_images:
            self._log_images(trace, det_ids, image, depth, masks)
            shown = points_per_track(len(trace.tracks)) if self._display_points else None
            for track in trace.tracks:
                self._add_cloud(frame_index, track, trace.voxel_size, shown)
        self._add_boxes(frame_index, trace, det_ids)
        self._add_tracks(frame_index, trace)
        for track_id, state in self._lives.changes(trace, det_ids):
            cell = {(rr.StateChange, "state"): np.array([state], dtype=object)}
            self._buffer.add(TrackLives.path(track_id), frame_index, cell)
        written: set[str] = set()
        for stage in trace.stages:
            written |= self._add_stage(frame_index, stage)
        self._clear_absent(written)
        self._add_events(frame_index, trace)
        if trace.clouds is not None:
            counts = {k: np.int64(v) for k, v in trace.clouds.summary().items() if isinstance(v, int)}
            occupied = np.array(trace.clouds.occupied_voxels, np.int64)
            self._buffer.add(CLOUD_STATS, frame_index, any_values(**counts, occupied_voxels=occupied))
            for quantity, value in depth_quality_plots(trace.clouds).items():
                scalar = {(rr.Scalars, "scalars"): np.array([value], np.float64)}
                self._buffer.add(f"{DEPTH_QUALITY}/{quantity}", frame_index, scalar)
        self._buffer.add(
            SUMMARY,
            frame_index,
            any_values(
                tracker_frame=np.int64(trace.frame_index),
                voxel_size=np.float64(trace.voxel_size),
                detections=np.int64(trace.detections.boxes.shape[0]),
                track_ids=np.array(live, np.int64),
                reported=np.int64(trace.outputs.shape[0]),
                stages=np.array([s.name for s in trace.stages], dtype=str),
            ),
        )
        self.frames_logged += 1
        self._buffer.frames += 1
        if self._buffer.due():
            self._send()

    def _log_images(
        self,
        trace: FrameTrace,
        det_ids: np.ndarray,
        image: np.ndarray | None,
        depth: np.ndarray | None,
        masks: Sequence[InstanceMask] | None,
    ) -> None:
        rec = self._rec
        if image is not None:
            rec.log(RGB, rr.EncodedImage(contents=jpeg(image, self.jpeg_quality), media_type="image/jpeg"))
        if depth is not None:
            rec.log(DEPTH, encode_depth(depth, self.depth_unit, self.depth_storage))
        if masks is not None:
            ids = np.where(det_ids >= 0, det_ids, UNMATCHED_DETECTION_ID)
            shape = (self.sequence.height, self.sequence.width)
            painted = paint_masks(masks, ids, trace.detections.depth, shape)
            stride = self._mask_stride
            rec.log(MASKS, rr.SegmentationImage(np.ascontiguousarray(painted[::stride, ::stride])))

    def _add_cloud(self, frame: int, track: TrackTrace, voxel_size: float, shown: int | None) -> None:
        """The track's cloud (every point, or a display cloud of `shown` points: compact.py) and its
        voxels, always those of the whole cloud."""
        base = track_path(track.track_id)
        points = track.cloud if shown is None else display_cloud(track.cloud, shown)
        self._buffer.add(f"{base}/points", frame, {(rr.Points3D, "positions"): points})
        voxels = voxel_indices(track.cloud, voxel_size)
        centres = (voxels.astype(np.float64) + 0.5) * voxel_size
        # The frame's edge (it may change from frame to frame): one half size for all of the boxes.
        half = np.full((1, 3), voxel_size / 2)
        self._buffer.add(
            f"{base}/voxels", frame, {(rr.Boxes3D, "centers"): centres, (rr.Boxes3D, "half_sizes"): half}
        )

    def _add_boxes(self, frame: int, trace: FrameTrace, det_ids: np.ndarray) -> None:
        dets = trace.detections
        shown_ids = np.where(det_ids >= 0, det_ids, UNMATCHED_DETECTION_ID)
        self._buffer.add(
            DETECTIONS,
            frame,
            boxes_cells(dets.boxes, shown_ids)
            | any_values(
                count=np.int64(dets.boxes.shape[0]),
                boxes=dets.boxes.reshape(-1),
                tier=dets.tier.astype(np.int64),
                depth=dets.depth.astype(np.float64),
                occlusion=dets.occlusion.astype(np.float64),
                occluder=dets.occluder.astype(np.int64),
                track_id=det_ids,
            ),
        )
        predicted = np.array([t.predicted_box for t in trace.tracks]).reshape(-1, 4)
        self._buffer.add(
            PREDICTED, frame, boxes_cells(predicted, np.array([t.track_id for t in trace.tracks]))
        )
        outputs = trace.outputs
        ids = outputs[:, 4].astype(np.int64)
        self._buffer.add(
            TRACK_BOXES,
            frame,
            boxes_cells(outputs[:, :4], ids)
            | any_values(
                count=np.int64(outputs.shape[0]),
                track_id=ids,
                box=outputs[:, :4].reshape(-1),
                score=outputs[:, 5].copy(),
                det_index=outputs[:, 6].astype(np.int64),
            ),
        )

    def _add_tracks(self, frame: int, trace: FrameTrace) -> None:
        """Clear the tracks that are gone; keep each live track's filter and ellipsoid for sending."""
        live = {t.track_id for t in trace.tracks}
        for track_id in sorted(self._live_tracks - live):
            # Flat clears of each entity the track has (Rerun 0.47 deprecates recursive ones).
            for part in TRACK_PARTS if self._with_images else LIGHT_TRACK_PARTS:
                self._rec.log(f"{track_path(track_id)}/{part}", rr.Clear(recursive=False))
        self._live_tracks = live
        if not trace.tracks:
            return
        ellipsoids: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = [None] * len(trace.tracks)
        if self.camera is not None and trace.tracks[0].state.shape[0] == 9:
            # Without the depth state the uncertainty has no camera-space form.
            states = np.array([t.state for t in trace.tracks])
            covariances = np.array([t.covariance for t in trace.tracks])
            centres, half_sizes, rotations = camera_ellipsoids(states, covariances, self.camera)
            finite = np.isfinite(centres).all(axis=1) & np.isfinite(half_sizes).all(axis=1)
            ellipsoids = [
                (centres[i], half_sizes[i], rotations[i]) if finite[i] else None
                for i in range(len(trace.tracks))
            ]
        for track, ellipsoid in zip(trace.tracks, ellipsoids, strict=True):
            row = TrackRow(frame, replace(track, cloud=NO_CLOUD), ellipsoid)
            self._track_rows.setdefault(track.track_id, []).append(row)

    def _send_tracks(self) -> None:
        """Each track's buffered frames as columns: KF values, plot series, covariance ellipsoid."""
        for track_id, rows in self._track_rows.items():
            send_track(self._rec, track_id, rows)
        self._track_rows = {}

    def _add_stage(self, frame: int, stage: StageTrace) -> set[str]:
        """Buffer (or log) the stage's matrices, pictures, table and decisions; the paths written."""
        written = self._pictures.add(frame, stage)
        for cue, matrix in stage.cues.items():
            path = association_path(stage.name, cue)
            cells: dict[Cell, np.ndarray] = {(rr.Tensor, "data"): matrix}
            self._buffer.add(
                path, frame, cells | any_values(det_rows=stage.det_rows, track_ids=stage.track_ids)
            )
            written.add(path)
        if self.matrix_tables:
            path = association_path(stage.name, MATRIX_TABLE)
            # An object array holds the Python string (a byte per character), not numpy's 4 per character.
            text = {
                (rr.TextDocument, "text"): np.array([stage_markdown(stage)], dtype=object),
                (rr.TextDocument, "media_type"): np.array(["text/markdown"], dtype=str),
            }
            self._buffer.add(path, frame, text)
            written.add(path)
        path = association_path(stage.name, "matches")
        self._buffer.add(
            path,
            frame,
            any_values(
                det_rows=stage.det_rows,
                track_ids=stage.track_ids,
                match_det_rows=stage.matches[:, 0],
                match_track_ids=stage.matches[:, 1],
                rejected_det_rows=stage.rejected[:, 0],
                rejected_track_ids=stage.rejected[:, 1],
                gate=stage.gate.reshape(-1),
                shortcut=np.bool_(stage.shortcut),
                geometric_cue=np.array([stage.geometric_cue], dtype=str),
                cues=np.array(list(stage.cues), dtype=str),
            ),
        )
        written.add(path)
        return written

    def _clear_absent(self, written: set[str]) -> None:
        """Clear the association entities (matrices, pictures, tables) written before but not at this
        frame, so that no view shows a stale matrix."""
        for path in sorted(self._association_paths - written):
            self._rec.log(path, rr.Clear(recursive=False))
        self._association_paths = written

    def _add_event(self, frame: int, text: str, level: str, **fields: Any) -> None:
        self._buffer.add(
            EVENTS,
            frame,
            {
                (rr.TextLog, "text"): np.array([text], dtype=str),
                (rr.TextLog, "level"): np.array([level], dtype=str),
            },
            tag="text",
        )
        self._buffer.add(EVENTS, frame, any_values(**fields), tag="values")

    def _add_events(self, frame: int, trace: FrameTrace) -> None:
        for event in trace.events:
            where = f" (detection {event.det_index})" if event.det_index >= 0 else ""
            note = f": {event.detail}" if event.detail else ""
            self._add_event(
                frame,
                f"track {event.track_id} {event.kind}{where}{note}",
                "DEBUG" if event.kind == "lost" else "INFO",
                kind=np.array([event.kind], dtype=str),
                track_id=np.int64(event.track_id),
                det_index=np.int64(event.det_index),
                gt_id=np.int64(-1),
                prev_track_id=np.int64(-1),
                prev_match_frame=np.int64(-1),
                detail=np.array([event.detail], dtype=str),
            )

    def log_id_switches(self, switches: Sequence[IdSwitchEvent]) -> None:
        """Add identity switches against ground truth (known once the run is evaluated) as events at
        their frames: kind id_switch, track_id = the new track, prev_track_id, gt_id, prev_match_frame."""
        if self._closed:
            raise RuntimeError(f"{self.path}: recording already closed")
        for switch in switches:
            self._add_event(
                switch.frame,
                f"ID switch: GT {switch.gt_id} track {switch.prev_tracker_id} -> {switch.new_tracker_id}",
                "WARN",
                kind=np.array(["id_switch"], dtype=str),
                track_id=np.int64(switch.new_tracker_id),
                det_index=np.int64(-1),
                gt_id=np.int64(switch.gt_id),
                prev_track_id=np.int64(switch.prev_tracker_id),
                prev_match_frame=np.int64(switch.prev_match_frame),
                detail=np.array(
                    [f"last matched to {switch.prev_tracker_id} at frame {switch.prev_match_frame}"]
                ),
            )

    def log_property(self, name: str, values: Mapping[str, Any]) -> None:
        """A recording property (properties.log_property), e.g. "metrics" once the run is evaluated."""
        log_property(self._rec, name, values)

    # --- end ----------------------------------------------------------------------------------------
    def _send(self) -> None:
        """Send everything buffered; the per-frame buffer (and so the summary) goes last."""
        started = time.monotonic()
        # What was sent before, and the images logged since (Rerun's batcher holds them), are in the file
        # before the rows that list their frames: a file cut short has the images of every frame it
        # lists, and a file sink stopped by a full disk is found here (file_sink), at most a send late.
        flush(self._rec, self.partial_path)
        self._send_tracks()
        self._buffer.send(self._rec)
        self._buffer.last_send_seconds = time.monotonic() - started

    def close(self, status: CloseStatus = "complete") -> None:
        """Send what is buffered, write the footer, and publish the file (see the module docstring)."""
        if self._closed:
            return
        self._closed = True
        rec = self._rec
        # A second Ctrl-C waits: a recording interrupted half-way through its close would not open.
        with held_interrupts():
            if status == "failed":
                abandon(rec)
                self.partial_path.unlink(missing_ok=True)
                return
            try:
                self._send()
                rec.send_property("end", rr.AnyValues(status=status, frames=self.frames_logged))
                flush(rec, self.partial_path)
            except InputError:  # a full disk: nothing half-written stays
                abandon(rec)
                self.partial_path.unlink(missing_ok=True)
                raise
            rec.disconnect()
            self.partial_path.replace(self.path)
            remove_stale_partials(self.path)
