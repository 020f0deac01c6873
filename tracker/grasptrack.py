"""GraspTracker: OC-SORT's frame loop with GRASPTrack's depth-aware cues, filling a FrameTrace.

Per frame: split detections by score (high > det_thresh, low in (low_score_thresh, det_thresh)),
measure each object's depth and point cloud, predict every track, then three stages:

1. high detections vs predicted tracks: geometric cue (2D IoU or voxel IoU) + direction consistency
   (OCM or DOCM) + appearance, OC-SORT's one-hit shortcut, the geometric gate;
2. BYTE (optional): low detections vs still unmatched predicted tracks, geometric cue only;
3. OCR: remaining high detections vs the last observations of the remaining tracks, geometric only.

Unmatched tracks start ORU bookkeeping, unmatched high detections start tracks, and tracks are
reported and deleted by OC-SORT's rules. With the `ocsort` preset every step is OC-SORT's.

The measurements are tracker.measurement's, the cue matrices tracker.stage_cues', the trace's parts
tracker.trace_builders'; this module is the order of the stages and what each decides.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tracker.assignment import associate_first_stage, associate_leftover
from tracker.cloud_stats import CloudStats
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.cues import iou2d
from tracker.depth_units import valid_depth
from tracker.frame import FrameInputs, FrameResult
from tracker.kalman import DepthNoise
from tracker.measurement import FrameMeasurer, MeasuredDetections, TrackShapes
from tracker.stage_counts import StageCounts
from tracker.stage_cues import first_stage_cues, geometric_cues
from tracker.timing import StageTimes
from tracker.trace import GEOMETRIC_CUE, FrameTrace, StageName, StageTrace, TrackEvent, TrackTrace
from tracker.trace_builders import detection_trace, finish_track_traces, stage_trace, track_trace
from tracker.track import Track


@dataclass(frozen=True)
class _Frame:
    """One update's measurements and predictions, handed from stage to stage, and what they record."""

    measurer: FrameMeasurer
    dets: MeasuredDetections
    predicted: np.ndarray
    """(T, 4) each track's predicted box, in the order of GraspTracker.tracks."""
    track_shapes: TrackShapes
    """Each track's cloud and pixel set for stages 1-2 (None where neither the stages nor the trace use
    them)."""
    last_boxes: np.ndarray
    """(T, 5) each track's last observation before this frame's matches (OCR compares with it)."""
    events: list[TrackEvent] | None
    """What happened to tracks this frame, in order (None when not tracing)."""
    stages: list[StageTrace]
    """The stages as traced, in order (empty when not tracing)."""
    counts: dict[str, StageCounts]
    """Each stage's pair counts, in order (traced or not)."""
    matched_rows: list[int] = field(default_factory=list)
    """Input rows matched so far this frame, in the order the stages took them."""


class StageOutcome(NamedTuple):
    """A stage's cue matrices and what it leaves unmatched for the stages after it."""

    cues: dict[str, np.ndarray]
    unmatched_rows: np.ndarray
    """Input rows of the stage's detections that no track took."""
    unmatched_tracks: np.ndarray
    """Indices into GraspTracker.tracks of the stage's tracks that no detection took."""


class GraspTracker:
    """Online multi-object tracker. `update` once per frame, in order, frames without detections included."""

    def __init__(self, config: TrackerConfig = GRASPTRACK, trace: bool = False) -> None:
        self.config = config
        self.trace_enabled = trace
        self.stage_times = StageTimes()
        """Seconds per stage over all updates (the box-prompted segmenter's under "prompts")."""
        self._depth_noise = (
            DepthNoise(
                p0=config.kf_depth_p0,
                velocity_p0=config.kf_depth_velocity_p0,
                q=config.kf_depth_q,
                velocity_q=config.kf_depth_velocity_q,
                r=config.kf_depth_r,
            )
            if config.depth_state
            else None
        )
        self.reset()

    def reset(self) -> None:
        self.tracks: list[Track] = []
        self.frame_count = 0
        self._next_id = 1
        self._voxel_edge: float | None = None
        """The last frame's voxel edge (a frame whose objects have no valid depth keeps it)."""

    @property
    def _geometric_cue(self) -> str:
        """Name of the cue that gates and assigns every stage."""
        return GEOMETRIC_CUE[self.config.association]

    # --- the frame loop -----------------------------------------------------------------------------
    def update(self, inputs: FrameInputs) -> FrameResult:
        """Track one frame: the paper's pipeline, each step timed under its name in `stage_times`.

        - split the detections by score, high (> det_thresh) and low (low_score_thresh, det_thresh), and
          measure the ones taking part: depth, cloud, DANC occlusion score ("measure");
        - predict every track ("predict") and build the tracks' clouds ("track clouds");
        - stage 1, high detections vs predicted tracks on the geometric cue, direction and appearance
          ("high");
        - stage 2, BYTE: low detections vs the tracks still unmatched, geometric cue only ("low");
        - stage 3, OCR: the high detections left vs those tracks' last observations ("ocr");
        - DANC for the tracks still unmatched, which miss this frame; births from the high detections
          left; OC-SORT's output rule and deaths after max_age ("births and deaths");
        - with tracing on, the FrameTrace of all of it ("trace").

        Returns the reported tracks (rows keep their input detection row), the FrameTrace when tracing
        (what the recording writer, the diff and the causes of ID switches read) and the CloudStats of
        the clouds the decisions used.
        """
        times = self.stage_times
        times.start()
        self.frame_count += 1
        measurer = FrameMeasurer(
            self.config, inputs, tracing=self.trace_enabled, times=times, previous_edge=self._voxel_edge
        )
        dets = measurer.detections(*self._split_by_score(inputs.detections[:, 4]))
        self._voxel_edge = measurer.voxel_size
        times.lap("measure")
        predicted, track_traces = self._predict()
        times.lap("predict")
        frame = _Frame(
            measurer,
            dets,
            predicted,
            track_shapes=measurer.track_shapes(self.tracks, predicted, dets),
            last_boxes=np.array([t.last_observation for t in self.tracks]).reshape(-1, 5),
            events=[] if self.trace_enabled else None,
            stages=[],
            counts={},
        )
        times.lap("track clouds")
        high = self._associate_high(frame)
        times.lap("high")
        tracks_left = self._associate_low(frame, high.unmatched_tracks)
        times.lap("low")
        rows_left, tracks_left = self._recover_by_ocr(frame, high.unmatched_rows, tracks_left)
        times.lap("ocr")
        self._occlude_and_miss(frame, tracks_left)
        self._births(frame, rows_left)
        outputs = self._report_and_prune(frame.events)
        clouds = measurer.cloud_stats(dets, frame.track_shapes.clouds, high.cues)
        times.lap("births and deaths")
        trace = None
        if self.trace_enabled:
            trace = self._frame_trace(frame, track_traces, outputs, clouds)
            times.lap("trace")
        voxel_size = measurer.voxel_size if self.config.needs_clouds else None
        return FrameResult(self.frame_count, outputs, trace, clouds, frame.counts, voxel_size)

    def _split_by_score(self, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows of the high (> det_thresh) and the low (low_score_thresh, det_thresh) detections."""
        cfg = self.config
        high_rows = np.flatnonzero(scores > cfg.det_thresh)
        low_rows = np.flatnonzero((scores > cfg.low_score_thresh) & (scores < cfg.det_thresh))
        return high_rows, low_rows

    def _predict(self) -> tuple[np.ndarray, list[TrackTrace]]:
        """Every track's predicted box, (T, 4), and when tracing each track as the stages see it; a track
        whose prediction is not finite is dropped, as in OC-SORT."""
        predicted = np.array([t.predict() for t in self.tracks]).reshape(-1, 4)
        finite = np.isfinite(predicted).all(axis=1)
        if not finite.all():
            self.tracks = [t for t, ok in zip(self.tracks, finite, strict=True) if ok]
            predicted = predicted[finite]
        if not self.trace_enabled:
            return predicted, []
        return predicted, [track_trace(t, box) for t, box in zip(self.tracks, predicted, strict=True)]

    # --- the stages ---------------------------------------------------------------------------------
    def _associate_high(self, frame: _Frame) -> StageOutcome:
        """Stage 1: the high detections vs every track at its predicted box, on the geometric cue plus
        direction and appearance, by OC-SORT's first-stage policy (the one-hit shortcut, then the gate)."""
        cfg = self.config
        rows = frame.dets.high_rows
        tracks = np.arange(len(self.tracks))
        cues = first_stage_cues(
            cfg, frame.measurer.voxel_size, frame.dets, rows, self.tracks, frame.predicted, frame.track_shapes
        )
        assignment = associate_first_stage(cues[self._geometric_cue], cues["total"], cfg.iou_threshold)
        self._apply_matches(frame, rows, tracks, assignment.matches, update_embedding=True)
        frame.counts["high"] = StageCounts.of(
            cues, self._geometric_cue, cfg.iou_threshold, assignment.matches.shape[0]
        )
        self._trace_stage(
            frame, "high", rows, tracks, cues, assignment.matches, assignment.rejected, assignment.shortcut
        )
        return StageOutcome(cues, rows[assignment.unmatched_rows], assignment.unmatched_cols)

    def _associate_low(self, frame: _Frame, tracks_left: np.ndarray) -> np.ndarray:
        """Stage 2, BYTE (use_byte): the low detections vs the predicted boxes of the tracks stage 1 left,
        on the geometric cue; a low-score match leaves the track's embedding alone. Returns the tracks
        still unmatched."""
        rows = frame.dets.low_rows
        if not (self.config.use_byte and rows.size and tracks_left.size):
            return tracks_left
        shapes = frame.track_shapes.subset(tracks_left)
        outcome = self._leftover_stage(
            frame, "low", rows, tracks_left, frame.predicted[tracks_left], shapes, update_embedding=False
        )
        return outcome.unmatched_tracks

    def _recover_by_ocr(
        self, frame: _Frame, rows_left: np.ndarray, tracks_left: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stage 3, OCR: the high detections left vs the last observations of the tracks left (a track
        lost for a while is looked for where it was last seen, not where its drifting prediction is).
        Returns the detections and the tracks still unmatched."""
        if not (rows_left.size and tracks_left.size):
            return rows_left, tracks_left
        shapes = frame.measurer.ocr_track_shapes(
            [self.tracks[i] for i in tracks_left],
            frame.last_boxes[tracks_left],
            frame.dets,
            frame.matched_rows,
        )
        outcome = self._leftover_stage(
            frame,
            "ocr",
            rows_left,
            tracks_left,
            frame.last_boxes[tracks_left, :4],
            shapes,
            update_embedding=True,
            recovered=True,
        )
        return outcome.unmatched_rows, outcome.unmatched_tracks

    def _leftover_stage(
        self,
        frame: _Frame,
        name: StageName,
        rows: np.ndarray,
        tracks: np.ndarray,
        track_boxes: np.ndarray,
        track_shapes: TrackShapes,
        *,
        update_embedding: bool,
        recovered: bool = False,
    ) -> StageOutcome:
        """The shape BYTE and OCR share: the geometric cue between detections (input rows) and tracks
        (indices into self.tracks, compared at the given boxes and shapes), OC-SORT's leftover
        assignment on it, the matches applied. As in OC-SORT the unmatched sets change only when some
        pair passed the threshold (they come back sorted then)."""
        threshold = self.config.iou_threshold
        cues = geometric_cues(
            self.config, frame.measurer.voxel_size, frame.dets, rows, track_boxes, track_shapes
        )
        geometric = cues[self._geometric_cue]
        kept, rejected = associate_leftover(geometric, threshold)
        self._apply_matches(frame, rows, tracks, kept, update_embedding=update_embedding, recovered=recovered)
        frame.counts[name] = StageCounts.of(cues, self._geometric_cue, threshold, kept.shape[0])
        self._trace_stage(frame, name, rows, tracks, cues, kept, rejected, shortcut=False)
        if geometric.max() > threshold:
            rows = np.setdiff1d(rows, rows[kept[:, 0]])
            tracks = np.setdiff1d(tracks, tracks[kept[:, 1]])
        return StageOutcome(cues, rows, tracks)

    def _apply_matches(
        self,
        frame: _Frame,
        rows: np.ndarray,
        tracks: np.ndarray,
        matches: np.ndarray,
        *,
        update_embedding: bool,
        recovered: bool = False,
    ) -> None:
        """Update each matched track (matches: [row, column] into the stage's rows and tracks)."""
        for row, col in matches:
            self._apply_match(
                self.tracks[tracks[col]],
                frame,
                int(rows[row]),
                update_embedding=update_embedding,
                recovered=recovered,
            )

    def _apply_match(
        self, track: Track, frame: _Frame, row: int, *, update_embedding: bool, recovered: bool
    ) -> None:
        cfg = self.config
        dets = frame.dets
        frame.matched_rows.append(row)
        detection = dets.boxes[row]
        gap = track.time_since_update
        reupdate = track.kf.frozen
        embedding = dets.embeddings[row] if (update_embedding and dets.embeddings is not None) else None
        trust = (detection[4] - cfg.det_thresh) / (1.0 - cfg.det_thresh) if cfg.det_thresh < 1.0 else 1.0
        alpha = cfg.embedding_ema_alpha + (1.0 - cfg.embedding_ema_alpha) * (1.0 - trust)
        occlusion = float(dets.occlusion[row])
        track.update(
            detection,
            row,
            depth=float(dets.depths[row]),
            noise_scale=1.0 + cfg.occlusion_alpha * occlusion if cfg.danc else 1.0,
            occlusion=occlusion,
            embedding=embedding,
            embedding_alpha=alpha,
            cloud=None if dets.clouds is None else dets.clouds.cloud(row).copy(),
            mask=None if dets.instance_masks is None else dets.instance_masks[row],
        )
        if frame.events is not None:
            if reupdate:
                frame.events.append(
                    TrackEvent(
                        "reupdated", track.id, row, f"ORU over {track.kf.last_gap} frames ({gap - 1} missed)"
                    )
                )
            if recovered:
                frame.events.append(
                    TrackEvent("recovered", track.id, row, "matched by OCR on its last observation")
                )

    def _trace_stage(
        self,
        frame: _Frame,
        name: StageName,
        rows: np.ndarray,
        tracks: np.ndarray,
        cues: dict[str, np.ndarray],
        kept: np.ndarray,
        rejected: np.ndarray,
        shortcut: bool,
    ) -> None:
        if self.trace_enabled:
            frame.stages.append(
                stage_trace(
                    name,
                    rows,
                    [self.tracks[i] for i in tracks],
                    cues,
                    self._geometric_cue,
                    self.config.iou_threshold,
                    kept,
                    rejected,
                    shortcut,
                )
            )

    # --- after the stages ---------------------------------------------------------------------------
    def _occlude_and_miss(self, frame: _Frame, tracks_left: np.ndarray) -> None:
        """The tracks no stage matched: DANC's occlusion test (with the depth state), then a missed frame
        each (ORU's bookkeeping starts at the first)."""
        cfg = self.config
        if cfg.danc and cfg.depth_state and tracks_left.size:
            self._occlude_missed_tracks(
                [self.tracks[i] for i in tracks_left], frame.predicted[tracks_left], frame.dets
            )
        for index in tracks_left:
            track = self.tracks[index]
            if frame.events is not None and track.time_since_update == 1:
                frame.events.append(TrackEvent("lost", track.id))
            track.mark_missed()

    def _occlude_missed_tracks(
        self, tracks: Sequence[Track], predicted: np.ndarray, dets: MeasuredDetections
    ) -> None:
        """DANC for tracks without a detection this frame, by their predicted box and filtered depth.

        A track is occluded when a nearer detection overlaps its predicted box by 2D IoU > occlusion_iou
        (an undetected track has no cloud of its own, so the box test is used whatever occlusion_test
        says); its process noise is scaled for the gap, and the ORU snapshot taken at the first miss keeps
        that scale for the virtual trajectory. A track that is not occluded keeps its scale.
        """
        cfg = self.config
        rows = dets.taking_part
        if not rows.size:
            return
        overlap = iou2d(predicted[:, :4], dets.boxes[rows, :4])
        track_depths = np.array([t.depth for t in tracks])
        with np.errstate(invalid="ignore"):
            nearer = dets.depths[rows][None, :] < track_depths[:, None]
        candidate = (overlap > cfg.occlusion_iou) & nearer
        scores = np.where(candidate, overlap, 0.0).max(axis=1)
        for track, score in zip(tracks, scores, strict=True):
            if score > 0.0:
                track.occlusion = float(score)
                track.kf.noise_scale = 1.0 + cfg.occlusion_alpha * float(score)

    def _births(self, frame: _Frame, rows_left: np.ndarray) -> None:
        """A new track for each high detection that no stage matched, in OC-SORT's order."""
        for row in rows_left:
            self._start_track(frame, int(row))

    def _start_track(self, frame: _Frame, row: int) -> None:
        cfg = self.config
        dets = frame.dets
        depth = float(dets.depths[row])
        if cfg.depth_state and not math.isfinite(depth):
            # No valid depth under the object: start from the frame's median depth rather than NaN (valid
            # in the frame's unit: relative depth's nearest pixels are 0).
            inputs = frame.measurer.inputs
            assert inputs.depth is not None
            valid = inputs.depth[valid_depth(inputs.depth, inputs.depth_unit)]
            depth = float(np.median(valid)) if valid.size else 1.0
        track = Track(
            self._next_id,
            dets.boxes[row],
            row,
            cfg.delta_t,
            depth=depth,
            depth_noise=self._depth_noise,
            embedding=None if dets.embeddings is None else dets.embeddings[row],
            cloud=None if dets.clouds is None else dets.clouds.cloud(row).copy(),
            docm_depth_scale=cfg.docm_depth_scale if cfg.docm else None,
            mask=None if dets.instance_masks is None else dets.instance_masks[row],
        )
        if cfg.danc:
            # Born occluded: the first predictions are as uncertain as those after an occluded match.
            track.occlusion = float(dets.occlusion[row])
            track.kf.noise_scale = 1.0 + cfg.occlusion_alpha * track.occlusion
        self._next_id += 1
        self.tracks.append(track)
        if frame.events is not None:
            frame.events.append(TrackEvent("birth", track.id, row))

    def _report_and_prune(self, events: list[TrackEvent] | None) -> np.ndarray:
        """OC-SORT's output rule (reverse track order) and deletion after max_age missed frames."""
        cfg = self.config
        rows = []
        index = len(self.tracks)
        for track in reversed(self.tracks):
            if track.time_since_update < 1 and (
                track.hit_streak >= cfg.min_hits or self.frame_count <= cfg.min_hits
            ):
                observed = track.last_observation.sum() >= 0
                score = track.last_observation[4] if observed else track.birth_detection[4]
                rows.append([*track.reported_box(), track.id, score, track.det_index])
            index -= 1
            if track.time_since_update > cfg.max_age:
                self.tracks.pop(index)
                if events is not None:
                    events.append(
                        TrackEvent("death", track.id, -1, f"unmatched for {track.time_since_update} frames")
                    )
        return np.array(rows, dtype=np.float64).reshape(-1, 7)

    def _frame_trace(
        self, frame: _Frame, track_traces: list[TrackTrace], outputs: np.ndarray, clouds: CloudStats | None
    ) -> FrameTrace:
        """Everything this update did, as the recording, the diff and the causes of ID switches read it."""
        finish_track_traces(track_traces, self.tracks, frame.track_shapes.clouds)
        assert frame.events is not None
        return FrameTrace(
            frame_index=self.frame_count,
            voxel_size=frame.measurer.voxel_size,
            depth_unit=frame.measurer.inputs.depth_unit,
            clouds=clouds,
            detections=detection_trace(frame.dets),
            tracks=track_traces,
            stages=frame.stages,
            events=frame.events,
            outputs=outputs,
        )
