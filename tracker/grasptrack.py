"""GraspTracker: OC-SORT's frame loop with GRASPTrack's depth-aware cues, filling a FrameTrace.

Per frame: split detections by score (high > det_thresh, low in (low_score_thresh, det_thresh)),
measure each object's depth and point cloud, predict every track, then three stages:

1. high detections vs predicted tracks: geometric cue (2D IoU or voxel IoU) + direction consistency
   (OCM or DOCM) + appearance, OC-SORT's one-hit shortcut, the geometric gate;
2. BYTE (optional): low detections vs still unmatched predicted tracks, geometric cue only;
3. OCR: remaining high detections vs the last observations of the remaining tracks, geometric only.

Unmatched tracks start ORU bookkeeping, unmatched high detections start tracks, and tracks are
reported and deleted by OC-SORT's rules. With the `ocsort` preset every step is OC-SORT's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tracker.assignment import Assignment, associate_first_stage, associate_leftover
from tracker.clouds import CloudSet
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.cues import iou2d
from tracker.frame import FrameInputs, FrameResult
from tracker.kalman import DepthNoise
from tracker.measurement import FrameMeasurer, MeasuredDetections
from tracker.stage_cues import GEOMETRIC_CUE, first_stage_cues, geometric_cues
from tracker.timing import StageTimes
from tracker.trace import FrameTrace, StageName, StageTrace, TrackEvent
from tracker.trace_builders import detection_trace, finish_track_traces, stage_trace, track_trace
from tracker.track import Track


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

    @property
    def _geometric_cue(self) -> str:
        """Name of the cue that gates and assigns every stage."""
        return GEOMETRIC_CUE[self.config.association]

    # --- the frame loop -----------------------------------------------------------------------------
    def update(self, inputs: FrameInputs) -> FrameResult:
        cfg = self.config
        times = self.stage_times
        times.start()
        self.frame_count += 1
        boxes = inputs.detections
        scores = boxes[:, 4]
        high_rows = np.flatnonzero(scores > cfg.det_thresh)
        low_rows = np.flatnonzero((scores > cfg.low_score_thresh) & (scores < cfg.det_thresh))
        measurer = FrameMeasurer(cfg, inputs, tracing=self.trace_enabled, times=times)
        dets = measurer.detections(high_rows, low_rows)
        high_rows, low_rows = dets.high_rows, dets.low_rows
        times.lap("measure")
        tracing = self.trace_enabled
        events: list[TrackEvent] = []
        stages: list[StageTrace] = []

        # Predict; a track whose prediction is not finite is dropped, as in OC-SORT.
        predicted = np.array([t.predict() for t in self.tracks]).reshape(-1, 4)
        finite = np.isfinite(predicted).all(axis=1)
        if not finite.all():
            self.tracks = [t for t, ok in zip(self.tracks, finite, strict=True) if ok]
            predicted = predicted[finite]
        tracks = self.tracks
        track_traces = (
            [track_trace(t, box) for t, box in zip(tracks, predicted, strict=True)] if tracing else []
        )
        times.lap("predict")
        track_clouds = measurer.track_clouds(tracks, predicted, dets)
        last_boxes = np.array([t.last_observation for t in tracks]).reshape(-1, 5)
        times.lap("track clouds")

        # Stage 1: high-score detections vs predicted tracks.
        stage1, stage1_cues = self._first_stage(dets, high_rows, predicted, track_clouds, measurer.voxel_size)
        for row, col in stage1.matches:
            self._apply_match(tracks[col], dets, int(high_rows[row]), events, update_embedding=True)
        unmatched_dets = stage1.unmatched_rows
        unmatched_trks = stage1.unmatched_cols
        if tracing:
            stages.append(
                self._trace_stage(
                    "high", high_rows, tracks, stage1_cues, stage1.matches, stage1.rejected, stage1.shortcut
                )
            )
        times.lap("high")

        # Stage 2 (BYTE): low-score detections vs the predicted boxes of the unmatched tracks.
        if cfg.use_byte and low_rows.size and unmatched_trks.size:
            cues = geometric_cues(
                cfg,
                measurer.voxel_size,
                dets,
                low_rows,
                predicted[unmatched_trks],
                None if track_clouds is None else track_clouds.subset(unmatched_trks),
            )
            geometric = cues[self._geometric_cue]
            kept, rejected = associate_leftover(geometric, cfg.iou_threshold)
            for row, col in kept:
                self._apply_match(
                    tracks[unmatched_trks[col]], dets, int(low_rows[row]), events, update_embedding=False
                )
            if tracing:
                stages.append(
                    self._trace_stage(
                        "low", low_rows, [tracks[i] for i in unmatched_trks], cues, kept, rejected, False
                    )
                )
            if geometric.max() > cfg.iou_threshold:
                unmatched_trks = np.setdiff1d(unmatched_trks, unmatched_trks[kept[:, 1]])
        times.lap("low")

        # Stage 3 (OCR): leftover high detections vs the tracks' last observations.
        if unmatched_dets.size and unmatched_trks.size:
            det_rows = high_rows[unmatched_dets]
            last_clouds = measurer.ocr_track_clouds(
                [tracks[i] for i in unmatched_trks], last_boxes[unmatched_trks]
            )
            cues = geometric_cues(
                cfg, measurer.voxel_size, dets, det_rows, last_boxes[unmatched_trks, :4], last_clouds
            )
            geometric = cues[self._geometric_cue]
            kept, rejected = associate_leftover(geometric, cfg.iou_threshold)
            for row, col in kept:
                self._apply_match(
                    tracks[unmatched_trks[col]],
                    dets,
                    int(det_rows[row]),
                    events,
                    update_embedding=True,
                    recovered=True,
                )
            if tracing:
                stages.append(
                    self._trace_stage(
                        "ocr", det_rows, [tracks[i] for i in unmatched_trks], cues, kept, rejected, False
                    )
                )
            if geometric.max() > cfg.iou_threshold:
                unmatched_dets = np.setdiff1d(unmatched_dets, unmatched_dets[kept[:, 0]])
                unmatched_trks = np.setdiff1d(unmatched_trks, unmatched_trks[kept[:, 1]])
        times.lap("ocr")

        if cfg.danc and cfg.depth_state and unmatched_trks.size:
            self._occlude_missed_tracks(
                [tracks[i] for i in unmatched_trks],
                predicted[unmatched_trks],
                dets,
            )
        for col in unmatched_trks:
            track = tracks[col]
            if tracing and track.time_since_update == 1:
                events.append(TrackEvent("lost", track.id))
            track.mark_missed()

        for row in unmatched_dets:
            self._start_track(dets, int(high_rows[row]), inputs, events if tracing else None)

        outputs = self._report_and_prune(events if tracing else None)
        clouds = measurer.cloud_stats(dets, track_clouds, stage1_cues)
        times.lap("births and deaths")
        trace = None
        if tracing:
            finish_track_traces(track_traces, self.tracks, track_clouds)
            trace = FrameTrace(
                frame_index=self.frame_count,
                voxel_size=measurer.voxel_size,
                depth_unit=inputs.depth_unit,
                clouds=clouds,
                detections=detection_trace(dets),
                tracks=track_traces,
                stages=stages,
                events=events,
                outputs=outputs,
            )
            times.lap("trace")
        return FrameResult(self.frame_count, outputs, trace, clouds)

    # --- stages ---------------------------------------------------------------------------------------
    def _first_stage(
        self,
        dets: MeasuredDetections,
        rows: np.ndarray,
        predicted: np.ndarray,
        track_clouds: CloudSet | None,
        voxel_size: float,
    ) -> tuple[Assignment, dict[str, np.ndarray]]:
        cfg = self.config
        cues = first_stage_cues(cfg, voxel_size, dets, rows, self.tracks, predicted, track_clouds)
        return associate_first_stage(cues[self._geometric_cue], cues["total"], cfg.iou_threshold), cues

    def _apply_match(
        self,
        track: Track,
        dets: MeasuredDetections,
        row: int,
        events: list[TrackEvent],
        update_embedding: bool,
        recovered: bool = False,
    ) -> None:
        cfg = self.config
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
        )
        if self.trace_enabled:
            if reupdate:
                events.append(
                    TrackEvent(
                        "reupdated", track.id, row, f"ORU over {track.kf.last_gap} frames ({gap - 1} missed)"
                    )
                )
            if recovered:
                events.append(
                    TrackEvent("recovered", track.id, row, "matched by OCR on its last observation")
                )

    def _start_track(
        self, dets: MeasuredDetections, row: int, inputs: FrameInputs, events: list[TrackEvent] | None
    ) -> None:
        cfg = self.config
        depth = float(dets.depths[row])
        if cfg.depth_state and not math.isfinite(depth):
            # No valid depth under the object: start from the frame's median depth rather than NaN.
            assert inputs.depth is not None
            valid = inputs.depth[np.isfinite(inputs.depth) & (inputs.depth > 0)]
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
        )
        if cfg.danc:
            # Born occluded: the first predictions are as uncertain as those after an occluded match.
            track.occlusion = float(dets.occlusion[row])
            track.kf.noise_scale = 1.0 + cfg.occlusion_alpha * track.occlusion
        self._next_id += 1
        self.tracks.append(track)
        if events is not None:
            events.append(TrackEvent("birth", track.id, row))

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

    # --- tracing ------------------------------------------------------------------------------------
    def _trace_stage(
        self,
        name: StageName,
        det_rows: np.ndarray,
        tracks: Sequence[Track],
        cues: dict[str, np.ndarray],
        kept: np.ndarray,
        rejected: np.ndarray,
        shortcut: bool,
    ) -> StageTrace:
        return stage_trace(
            name,
            det_rows,
            tracks,
            cues,
            self._geometric_cue,
            self.config.iou_threshold,
            kept,
            rejected,
            shortcut,
        )
