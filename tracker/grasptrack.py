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
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tracker.assignment import Assignment, associate_first_stage, associate_leftover
from tracker.cloud_stats import CloudStats
from tracker.clouds import CloudSet, measure_objects
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.cues import (
    adaptive_appearance_weight,
    cosine_similarity,
    direction_cost,
    iou2d,
    motion_points,
    occlusion_scores,
)
from tracker.frame import FrameInputs, FrameResult
from tracker.kalman import DepthNoise
from tracker.masks import InstanceMask
from tracker.timing import StageTimes
from tracker.trace import (
    DETECTION_TIER_HIGH,
    DETECTION_TIER_LOW,
    DetectionTrace,
    FrameTrace,
    StageName,
    StageTrace,
    TrackEvent,
    TrackTrace,
)
from tracker.track import Track
from tracker.voxels import occupied_voxel_counts, voxel_iou_matrix

EMPTY_CLOUD = np.empty((0, 3), np.float32)


@dataclass
class _Detections:
    """This frame's detections and what was measured on them (arrays indexed by input row)."""

    boxes: np.ndarray
    depths: np.ndarray
    clouds: CloudSet | None
    """One cloud per input row (empty for rows below the low threshold)."""
    occlusion: np.ndarray
    occluder: np.ndarray
    embeddings: np.ndarray | None
    pixels: np.ndarray
    """Lattice pixels under each row's mask (or box), valid depth or not (0 where not measured)."""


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
        self._voxel_size = self.config.voxel_size_for("m")
        self.tracks: list[Track] = []
        self.frame_count = 0
        self._next_id = 1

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
        self._voxel_size = cfg.voxel_size_for(inputs.depth_unit)
        dets = self._measure(inputs, np.union1d(high_rows, low_rows))
        if cfg.association == "voxel" and cfg.empty_cloud == "skip" and dets.clouds is not None:
            # A detection without a cloud takes no part in this frame: no match, no birth.
            has_cloud = dets.clouds.sizes > 0
            high_rows, low_rows = high_rows[has_cloud[high_rows]], low_rows[has_cloud[low_rows]]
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
            [self._trace_track(t, box) for t, box in zip(tracks, predicted, strict=True)] if tracing else []
        )
        times.lap("predict")
        track_clouds = self._track_clouds(
            inputs, predicted, bool(high_rows.size or (cfg.use_byte and low_rows.size))
        )
        last_boxes = np.array([t.last_observation for t in tracks]).reshape(-1, 5)
        times.lap("track clouds")

        # Stage 1: high-score detections vs predicted tracks.
        stage1, stage1_cues = self._first_stage(dets, high_rows, predicted, track_clouds)
        for row, col in stage1.matches:
            self._apply_match(tracks[col], dets, int(high_rows[row]), events, update_embedding=True)
        unmatched_dets = stage1.unmatched_rows
        unmatched_trks = stage1.unmatched_cols
        if tracing:
            stages.append(
                self._stage_trace(
                    "high", high_rows, tracks, stage1_cues, stage1.matches, stage1.rejected, stage1.shortcut
                )
            )
        times.lap("high")

        # Stage 2 (BYTE): low-score detections vs the predicted boxes of the unmatched tracks.
        if cfg.use_byte and low_rows.size and unmatched_trks.size:
            cues = self._stage_cues(
                boxes[low_rows, :4], predicted[unmatched_trks], dets, low_rows, track_clouds, unmatched_trks
            )
            geometric = cues[self._geometric_name]
            kept, rejected = associate_leftover(geometric, cfg.iou_threshold)
            for row, col in kept:
                self._apply_match(
                    tracks[unmatched_trks[col]], dets, int(low_rows[row]), events, update_embedding=False
                )
            if tracing:
                stages.append(
                    self._stage_trace(
                        "low", low_rows, [tracks[i] for i in unmatched_trks], cues, kept, rejected, False
                    )
                )
            if geometric.max() > cfg.iou_threshold:
                unmatched_trks = np.setdiff1d(unmatched_trks, unmatched_trks[kept[:, 1]])
        times.lap("low")

        # Stage 3 (OCR): leftover high detections vs the tracks' last observations.
        if unmatched_dets.size and unmatched_trks.size:
            det_rows = high_rows[unmatched_dets]
            last_clouds = self._ocr_track_clouds(
                inputs, [tracks[i] for i in unmatched_trks], last_boxes[unmatched_trks]
            )
            cues = self._stage_cues(
                boxes[det_rows, :4],
                last_boxes[unmatched_trks, :4],
                dets,
                det_rows,
                last_clouds,
                np.arange(unmatched_trks.size),
            )
            geometric = cues[self._geometric_name]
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
                    self._stage_trace(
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
                np.union1d(high_rows, low_rows),
            )
        for col in unmatched_trks:
            track = tracks[col]
            if tracing and track.time_since_update == 1:
                events.append(TrackEvent("lost", track.id))
            track.mark_missed()

        for row in unmatched_dets:
            self._start_track(dets, int(high_rows[row]), inputs, events if tracing else None)

        outputs = self._report_and_prune(events if tracing else None)
        clouds = self._cloud_stats(
            dets, np.union1d(high_rows, low_rows), high_rows, track_clouds, stage1_cues
        )
        times.lap("births and deaths")
        trace = None
        if tracing:
            self._finish_track_traces(track_traces, track_clouds)
            trace = FrameTrace(
                frame_index=self.frame_count,
                voxel_size=self._voxel_size,
                depth_unit=inputs.depth_unit,
                clouds=clouds,
                detections=self._trace_detections(dets, high_rows, low_rows, scores),
                tracks=track_traces,
                stages=stages,
                events=events,
                outputs=outputs,
            )
            times.lap("trace")
        return FrameResult(self.frame_count, outputs, trace, clouds)

    # --- measurement --------------------------------------------------------------------------------
    def _measure(self, inputs: FrameInputs, rows: np.ndarray) -> _Detections:
        """Depth, cloud and occlusion score of the detections that take part (score > low threshold).

        What the configuration needs is measured or the frame is refused; what only the trace would show
        is measured when the frame carries its inputs and skipped otherwise, so tracing never changes
        which frames are accepted or what is decided.
        """
        cfg = self.config
        boxes = inputs.detections
        count = boxes.shape[0]
        depths = np.full(count, math.nan)
        pixels = np.zeros(count, np.int64)
        clouds: CloudSet | None = None
        occlusion = np.zeros(count)
        occluder = np.full(count, -1, np.int64)
        embeddings = inputs.embeddings if cfg.appearance else None
        if cfg.needs_depth:
            if inputs.depth is None:
                raise ValueError("this configuration needs a depth map for every frame; the frame has none")
            masks = self._detection_masks(inputs, rows)
            build_clouds = cfg.needs_clouds or (self.trace_enabled and self._can_build_clouds(inputs))
        elif self.trace_enabled and inputs.depth is not None and self._has_masks(inputs):
            masks = self._detection_masks(inputs, rows)
            build_clouds = self._can_build_clouds(inputs)
        else:
            return _Detections(boxes, depths, None, occlusion, occluder, embeddings, pixels)
        assert inputs.depth is not None
        row_depths, row_clouds, row_pixels = measure_objects(
            inputs.depth,
            inputs.depth_unit,
            inputs.camera,
            boxes[rows, :4],
            masks,
            build_clouds=build_clouds,
            box_centre_principal_point=cfg.principal_point == "box_center",
            stride=cfg.cloud_stride,
        )
        depths[rows] = row_depths
        pixels[rows] = row_pixels
        if row_clouds is not None:
            clouds = row_clouds.placed(rows, count)
        if cfg.danc and rows.size:
            if cfg.occlusion_test == "voxel":
                assert clouds is not None
                overlap = voxel_iou_matrix(
                    clouds.subset(rows), clouds.subset(rows), self._voxel_size, cfg.voxel_grid
                )
            else:
                overlap = iou2d(boxes[rows, :4], boxes[rows, :4])
            row_scores, row_occluder = occlusion_scores(overlap, row_depths, cfg.occlusion_iou)
            occlusion[rows] = row_scores
            occluder[rows] = np.where(row_occluder >= 0, rows[np.maximum(row_occluder, 0)], -1)
        return _Detections(boxes, depths, clouds, occlusion, occluder, embeddings, pixels)

    def _has_masks(self, inputs: FrameInputs) -> bool:
        return self.config.projection == "box" or inputs.masks is not None

    def _detection_masks(self, inputs: FrameInputs, rows: np.ndarray) -> list[InstanceMask | None]:
        if self.config.projection == "box":
            return [None] * rows.size
        if inputs.masks is None:
            raise ValueError(
                "projection 'mask' needs one mask per detection; pass masks or use projection 'box'"
            )
        return [inputs.masks[r] for r in rows]

    def _clouds_for_boxes(self, inputs: FrameInputs, boxes: np.ndarray, segment: bool) -> CloudSet:
        """Clouds of arbitrary boxes on this frame: box pixels, or the segmenter's masks for them."""
        cfg = self.config
        if boxes.shape[0] == 0:
            return CloudSet.empty()
        assert inputs.depth is not None
        masks: list[InstanceMask | None] = [None] * boxes.shape[0]
        if segment and cfg.projection == "mask":
            if inputs.segment_boxes is None:
                raise ValueError(
                    "track_cloud 'predicted_box_mask' needs a box-prompted segmenter (segment_boxes)"
                )
            started = time.perf_counter()
            masks = list(inputs.segment_boxes(boxes[:, :4]))
            self.stage_times.aside("prompts", started)
            if len(masks) != boxes.shape[0]:
                raise ValueError(f"segmenter returned {len(masks)} masks for {boxes.shape[0]} boxes")
        _, clouds, _ = measure_objects(
            inputs.depth,
            inputs.depth_unit,
            inputs.camera,
            boxes[:, :4],
            masks,
            build_clouds=True,
            box_centre_principal_point=cfg.principal_point == "box_center",
            stride=cfg.cloud_stride,
        )
        assert clouds is not None
        return clouds

    def _can_build_clouds(self, inputs: FrameInputs) -> bool:
        """Whether this frame carries what clouds need (depth, camera, masks unless box projection)."""
        return inputs.depth is not None and inputs.camera is not None and self._has_masks(inputs)

    def _track_clouds(self, inputs: FrameInputs, predicted: np.ndarray, has_dets: bool) -> CloudSet | None:
        """Each track's cloud for stages 1-2 (None when neither the stages nor the trace use clouds)."""
        cfg = self.config
        if not self.tracks:
            return CloudSet.empty()
        required = cfg.needs_clouds and has_dets
        if not required and not (self.trace_enabled and self._can_build_clouds(inputs)):
            return None
        if cfg.track_cloud == "last_observed":
            return CloudSet.from_list([t.last_cloud for t in self.tracks])
        if not required and cfg.projection == "mask" and inputs.segment_boxes is None:
            return None  # only the trace would use them, and there is no segmenter to prompt
        return self._clouds_for_boxes(inputs, predicted, segment=True)

    def _ocr_track_clouds(
        self, inputs: FrameInputs, tracks: Sequence[Track], last_boxes: np.ndarray
    ) -> CloudSet | None:
        """Each track's cloud for OCR (None when neither the stage nor the trace uses clouds)."""
        cfg = self.config
        if not (cfg.association == "voxel" or (self.trace_enabled and self._can_build_clouds(inputs))):
            return None
        if (
            cfg.ocr_track_cloud == "last_box_mask"
            and inputs.segment_boxes is None
            and cfg.association != "voxel"
        ):
            return None
        observed = np.flatnonzero(last_boxes.sum(axis=1) >= 0)
        clouds = [EMPTY_CLOUD] * len(tracks)
        if cfg.ocr_track_cloud == "last_observed":
            # OC-SORT's placeholder rule: a track never matched has no last observation, so its birth
            # cloud does not stand in for one (its 2D placeholder box has IoU 0 too).
            for i in observed:
                clouds[i] = tracks[i].last_cloud
            return CloudSet.from_list(clouds)
        prompted = self._clouds_for_boxes(inputs, last_boxes[observed], segment=True)
        for k, i in enumerate(observed):
            clouds[i] = prompted.cloud(k)
        return CloudSet.from_list(clouds)

    # --- cues and stages ----------------------------------------------------------------------------
    @property
    def _geometric_name(self) -> str:
        return "voxel_iou" if self.config.association == "voxel" else "iou2d"

    def _stage_cues(
        self,
        det_boxes: np.ndarray,
        track_boxes: np.ndarray,
        dets: _Detections,
        det_rows: np.ndarray,
        track_clouds: CloudSet | None,
        track_cols: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """The stage's geometric cue (2D IoU, or voxel IoU of the clouds) and, when tracing, the other one.

        The other cue is computed only for the trace (so that a 2D-IoU run can be compared with a
        voxel run pair by pair) and only where its inputs exist; it never enters the decision.
        """
        cfg = self.config
        voxel = cfg.association == "voxel"
        # 2D IoU always: the geometric cue of 2D runs, the empty-cloud fallback and the depth-quality
        # diagnostic of voxel runs, and the other run's cue in a trace.
        cues: dict[str, np.ndarray] = {"iou2d": iou2d(det_boxes, track_boxes)}
        if det_rows.size == 0 or track_cols.size == 0:
            # Nothing to compare (e.g. a frame without detections): no clouds were built, none needed.
            if voxel or (dets.clouds is not None and track_clouds is not None):
                cues["voxel_iou"] = np.zeros((det_rows.size, track_cols.size))
        elif dets.clouds is not None and track_clouds is not None:
            det_clouds, trk_clouds = dets.clouds.subset(det_rows), track_clouds.subset(track_cols)
            overlap = voxel_iou_matrix(det_clouds, trk_clouds, self._voxel_size, cfg.voxel_grid)
            if voxel and cfg.empty_cloud == "iou2d":
                # Without a cloud on either side the box is the only geometry known: take its 2D IoU.
                empty = (det_clouds.sizes == 0)[:, None] | (trk_clouds.sizes == 0)[None, :]
                overlap = np.where(empty, cues["iou2d"], overlap)
            cues["voxel_iou"] = overlap
        elif voxel:
            raise ValueError("voxel association needs point clouds for detections and tracks")
        return cues

    def _first_stage(
        self,
        dets: _Detections,
        rows: np.ndarray,
        predicted: np.ndarray,
        track_clouds: CloudSet | None,
    ) -> tuple[Assignment, dict[str, np.ndarray]]:
        cfg = self.config
        tracks = self.tracks
        det_boxes = dets.boxes[rows]
        cues = self._stage_cues(det_boxes[:, :4], predicted, dets, rows, track_clouds, np.arange(len(tracks)))
        geometric = cues[self._geometric_name]
        depth_scale = cfg.docm_depth_scale if cfg.docm else None
        previous = [t.previous_observation() for t in tracks]
        prev_boxes = np.array([p[0] for p in previous]).reshape(-1, 5)
        prev_depths = np.array([p[1] for p in previous]) if cfg.docm else None
        det_depths = dets.depths[rows] if cfg.docm else None
        scale = 1.0 if depth_scale is None else depth_scale
        dims = 3 if cfg.docm else 2
        velocities = np.array(
            [t.velocity if t.velocity is not None else np.zeros(dims) for t in tracks]
        ).reshape(-1, dims)
        direction = direction_cost(
            motion_points(det_boxes[:, :4], det_depths, scale),
            motion_points(prev_boxes[:, :4], prev_depths, scale),
            prev_boxes[:, 4] >= 0,
            velocities,
            det_boxes[:, 4],
            cfg.inertia,
        )
        cues["direction"] = direction
        total = geometric + direction
        if dets.embeddings is not None and len(tracks) and rows.size:
            dim = dets.embeddings.shape[1]
            track_embeddings = np.array(
                [t.embedding if t.embedding is not None else np.zeros(dim) for t in tracks]
            )
            similarity = cosine_similarity(dets.embeddings[rows], track_embeddings)
            if cfg.appearance_needs_overlap:
                similarity[geometric <= 0] = 0.0
            weight = adaptive_appearance_weight(similarity, cfg.appearance_weight, cfg.appearance_aw_param)
            appearance = similarity * weight
            cues["appearance"] = similarity
            cues["appearance_weight"] = weight
            total = total + appearance
        cues["total"] = total
        return associate_first_stage(geometric, total, cfg.iou_threshold), cues

    def _apply_match(
        self,
        track: Track,
        dets: _Detections,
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
        self, dets: _Detections, row: int, inputs: FrameInputs, events: list[TrackEvent] | None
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
        self, tracks: Sequence[Track], predicted: np.ndarray, dets: _Detections, rows: np.ndarray
    ) -> None:
        """DANC for tracks without a detection this frame, by their predicted box and filtered depth.

        A track is occluded when a nearer detection overlaps its predicted box by 2D IoU > occlusion_iou
        (an undetected track has no cloud of its own, so the box test is used whatever occlusion_test
        says); its process noise is scaled for the gap, and the ORU snapshot taken at the first miss keeps
        that scale for the virtual trajectory. A track that is not occluded keeps its scale.
        """
        cfg = self.config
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

    def _cloud_stats(
        self,
        dets: _Detections,
        rows: np.ndarray,
        high_rows: np.ndarray,
        track_clouds: CloudSet | None,
        stage1: dict[str, np.ndarray],
    ) -> CloudStats | None:
        """The depth-quality figures of the clouds the decisions used (None when they used none)."""
        if not self.config.needs_clouds or dets.clouds is None:
            return None
        det_sizes = dets.clouds.sizes[rows]
        track_sizes = np.zeros(0, np.int64) if track_clouds is None else track_clouds.sizes
        filled = rows[det_sizes > 0]
        stats = {"pairs": 0, "pairs_zero": 0, "pairs_one": 0}
        voxel = stage1.get("voxel_iou")
        if voxel is not None and voxel.size and "iou2d" in stage1 and track_clouds is not None:
            both = (dets.clouds.sizes[high_rows] > 0)[:, None] & (track_clouds.sizes > 0)[None, :]
            overlapping = both & (stage1["iou2d"] > 0)
            stats = {
                "pairs": int(overlapping.sum()),
                "pairs_zero": int((overlapping & (voxel == 0.0)).sum()),
                "pairs_one": int((overlapping & (voxel == 1.0)).sum()),
            }
        occupied = occupied_voxel_counts(dets.clouds.subset(filled), self._voxel_size)
        return CloudStats(
            detections=int(det_sizes.size),
            empty_detections=int(np.count_nonzero(det_sizes == 0)),
            tracks=int(track_sizes.size),
            empty_tracks=int(np.count_nonzero(track_sizes == 0)),
            pixels=int(dets.pixels[rows].sum()),
            valid_pixels=int(det_sizes.sum()),
            occupied_voxels=tuple(int(v) for v in occupied),
            **stats,
        )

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
    def _trace_track(self, track: Track, predicted_box: np.ndarray) -> TrackTrace:
        return TrackTrace(
            track_id=track.id,
            predicted_box=predicted_box,
            state=track.kf.x.copy(),
            covariance=track.kf.P.copy(),
            noise_scale=track.kf.noise_scale,
            occlusion=track.occlusion,
            age=track.age,
            hit_streak=track.hit_streak,
            time_since_update=track.time_since_update,
            last_observation=track.last_observation.copy(),
            cloud=EMPTY_CLOUD,
        )

    def _finish_track_traces(self, traces: list[TrackTrace], clouds: CloudSet | None) -> None:
        alive = {t.id: t for t in self.tracks}
        for i, trace in enumerate(traces):
            if clouds is not None:
                trace.cloud = clouds.cloud(i)
            track = alive.get(trace.track_id)
            if track is not None:
                trace.posterior_state = track.kf.x.copy()
                trace.posterior_covariance = track.kf.P.copy()

    def _trace_detections(
        self, dets: _Detections, high_rows: np.ndarray, low_rows: np.ndarray, scores: np.ndarray
    ) -> DetectionTrace:
        tier = np.zeros(scores.shape[0], np.int8)
        tier[low_rows] = DETECTION_TIER_LOW
        tier[high_rows] = DETECTION_TIER_HIGH
        clouds = [] if dets.clouds is None else dets.clouds.as_list()
        return DetectionTrace(
            boxes=dets.boxes.copy(),
            tier=tier,
            depth=dets.depths.copy(),
            occlusion=dets.occlusion.copy(),
            occluder=dets.occluder.copy(),
            clouds=list(clouds),
        )

    def _stage_trace(
        self,
        name: StageName,
        det_rows: np.ndarray,
        tracks: Sequence[Track],
        cues: dict[str, np.ndarray],
        kept: np.ndarray,
        rejected: np.ndarray,
        shortcut: bool,
    ) -> StageTrace:
        track_ids = np.array([t.id for t in tracks], dtype=np.int64)
        geometric = cues[self._geometric_name]

        def pairs(indices: np.ndarray) -> np.ndarray:
            return (
                np.stack([det_rows[indices[:, 0]], track_ids[indices[:, 1]]], axis=1)
                .reshape(-1, 2)
                .astype(np.int64)
            )

        return StageTrace(
            name=name,
            det_rows=det_rows.astype(np.int64),
            track_ids=track_ids,
            cues={k: np.asarray(v, dtype=np.float64).copy() for k, v in cues.items()},
            geometric_cue=self._geometric_name,
            gate=geometric >= self.config.iou_threshold,
            shortcut=shortcut,
            matches=pairs(kept),
            rejected=pairs(rejected),
        )
