"""What the tracker measures on one frame: each detection's depth, cloud and DANC occlusion score, the
tracks' clouds for the stages, and how good those clouds were (CloudStats).

What the configuration needs is measured or the frame is refused; what only the trace would show is
measured when the frame carries its inputs and skipped otherwise, so tracing never changes which frames
are accepted or what is decided.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tracker.cloud_stats import CloudStats
from tracker.clouds import EMPTY_CLOUD, CloudSet, measure_objects
from tracker.config import TrackerConfig
from tracker.cues import iou2d, occlusion_scores
from tracker.frame import FrameInputs
from tracker.masks import InstanceMask
from tracker.timing import StageTimes
from tracker.track import Track
from tracker.voxels import occupied_voxel_counts, voxel_iou_matrix


@dataclass(frozen=True)
class MeasuredDetections:
    """This frame's detections, the rows each stage takes, and what was measured on them (arrays indexed
    by input row)."""

    boxes: np.ndarray
    high_rows: np.ndarray
    """Rows of stage 1 and OCR, which may start tracks (score > det_thresh; under empty_cloud 'skip' only
    those with a cloud), ascending."""
    low_rows: np.ndarray
    """Rows of the BYTE stage only (low_score_thresh < score < det_thresh; likewise), ascending."""
    depths: np.ndarray
    clouds: CloudSet | None
    """One cloud per input row (empty for rows below the low threshold)."""
    occlusion: np.ndarray
    occluder: np.ndarray
    embeddings: np.ndarray | None
    pixels: np.ndarray
    """Lattice pixels under each row's mask (or box), valid depth or not (0 where not measured)."""

    @property
    def taking_part(self) -> np.ndarray:
        """The rows that take part in this frame (high and low), ascending."""
        return np.union1d(self.high_rows, self.low_rows)


class FrameMeasurer:
    """Measures one frame's objects for one configuration; the tracker makes one per update. The
    box-prompted segmenter's seconds go to `times` under "prompts": they are perception, not tracking."""

    def __init__(
        self, config: TrackerConfig, inputs: FrameInputs, *, tracing: bool, times: StageTimes
    ) -> None:
        self.config = config
        self.inputs = inputs
        self.tracing = tracing
        self.voxel_size = config.voxel_size_for(inputs.depth_unit)
        """Voxel edge used on this frame, in its depth unit (the configured value or the unit's default)."""
        self._times = times

    def detections(self, high_rows: np.ndarray, low_rows: np.ndarray) -> MeasuredDetections:
        """Depth, cloud and occlusion score of the detections that take part (score > low threshold).

        Under empty_cloud 'skip' (voxel association) a detection without a cloud is then left out of
        high_rows and low_rows.
        """
        cfg, inputs = self.config, self.inputs
        rows = np.union1d(high_rows, low_rows)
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
            masks = self._detection_masks(rows)
            build_clouds = cfg.needs_clouds or (self.tracing and self._can_build_clouds())
        elif self.tracing and inputs.depth is not None and self._has_masks():
            masks = self._detection_masks(rows)
            build_clouds = self._can_build_clouds()
        else:
            return MeasuredDetections(
                boxes, high_rows, low_rows, depths, None, occlusion, occluder, embeddings, pixels
            )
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
                    clouds.subset(rows), clouds.subset(rows), self.voxel_size, cfg.voxel_grid
                )
            else:
                overlap = iou2d(boxes[rows, :4], boxes[rows, :4])
            row_scores, row_occluder = occlusion_scores(overlap, row_depths, cfg.occlusion_iou)
            occlusion[rows] = row_scores
            occluder[rows] = np.where(row_occluder >= 0, rows[np.maximum(row_occluder, 0)], -1)
        if cfg.association == "voxel" and cfg.empty_cloud == "skip" and clouds is not None:
            # A detection without a cloud takes no part in this frame: no match, no birth.
            has_cloud = clouds.sizes > 0
            high_rows, low_rows = high_rows[has_cloud[high_rows]], low_rows[has_cloud[low_rows]]
        return MeasuredDetections(
            boxes, high_rows, low_rows, depths, clouds, occlusion, occluder, embeddings, pixels
        )

    def track_clouds(
        self, tracks: Sequence[Track], predicted: np.ndarray, dets: MeasuredDetections
    ) -> CloudSet | None:
        """Each track's cloud for stages 1-2 (None when neither the stages nor the trace use clouds)."""
        cfg = self.config
        if not tracks:
            return CloudSet.empty()
        # The stages need clouds only when some detection will be compared with the tracks.
        has_dets = bool(dets.high_rows.size or (cfg.use_byte and dets.low_rows.size))
        required = cfg.needs_clouds and has_dets
        if not required and not (self.tracing and self._can_build_clouds()):
            return None
        if cfg.track_cloud == "last_observed":
            return CloudSet.from_list([t.last_cloud for t in tracks])
        if not required and cfg.projection == "mask" and self.inputs.segment_boxes is None:
            return None  # only the trace would use them, and there is no segmenter to prompt
        return self._clouds_for_boxes(predicted)

    def ocr_track_clouds(self, tracks: Sequence[Track], last_boxes: np.ndarray) -> CloudSet | None:
        """Each track's cloud for OCR (None when neither the stage nor the trace uses clouds)."""
        cfg = self.config
        if not (cfg.association == "voxel" or (self.tracing and self._can_build_clouds())):
            return None
        if (
            cfg.ocr_track_cloud == "last_box_mask"
            and self.inputs.segment_boxes is None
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
        prompted = self._clouds_for_boxes(last_boxes[observed])
        for k, i in enumerate(observed):
            clouds[i] = prompted.cloud(k)
        return CloudSet.from_list(clouds)

    def cloud_stats(
        self, dets: MeasuredDetections, track_clouds: CloudSet | None, stage1: dict[str, np.ndarray]
    ) -> CloudStats | None:
        """The depth-quality figures of the clouds the decisions used (None when they used none)."""
        if not self.config.needs_clouds or dets.clouds is None:
            return None
        rows = dets.taking_part
        det_sizes = dets.clouds.sizes[rows]
        track_sizes = np.zeros(0, np.int64) if track_clouds is None else track_clouds.sizes
        filled = rows[det_sizes > 0]
        stats = {"pairs": 0, "pairs_zero": 0, "pairs_one": 0}
        voxel = stage1.get("voxel_iou")
        if voxel is not None and voxel.size and "iou2d" in stage1 and track_clouds is not None:
            both = (dets.clouds.sizes[dets.high_rows] > 0)[:, None] & (track_clouds.sizes > 0)[None, :]
            overlapping = both & (stage1["iou2d"] > 0)
            stats = {
                "pairs": int(overlapping.sum()),
                "pairs_zero": int((overlapping & (voxel == 0.0)).sum()),
                "pairs_one": int((overlapping & (voxel == 1.0)).sum()),
            }
        occupied = occupied_voxel_counts(dets.clouds.subset(filled), self.voxel_size)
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

    def _has_masks(self) -> bool:
        return self.config.projection == "box" or self.inputs.masks is not None

    def _can_build_clouds(self) -> bool:
        """Whether this frame carries what clouds need (depth, camera, masks unless box projection)."""
        inputs = self.inputs
        return inputs.depth is not None and inputs.camera is not None and self._has_masks()

    def _detection_masks(self, rows: np.ndarray) -> list[InstanceMask | None]:
        if self.config.projection == "box":
            return [None] * rows.size
        if self.inputs.masks is None:
            raise ValueError(
                "projection 'mask' needs one mask per detection; pass masks or use projection 'box'"
            )
        return [self.inputs.masks[r] for r in rows]

    def _clouds_for_boxes(self, boxes: np.ndarray) -> CloudSet:
        """Clouds of arbitrary boxes on this frame: box pixels, or the segmenter's masks for them."""
        cfg, inputs = self.config, self.inputs
        if boxes.shape[0] == 0:
            return CloudSet.empty()
        assert inputs.depth is not None
        masks: list[InstanceMask | None] = [None] * boxes.shape[0]
        if cfg.projection == "mask":
            if inputs.segment_boxes is None:
                raise ValueError(
                    "track_cloud 'predicted_box_mask' needs a box-prompted segmenter (segment_boxes)"
                )
            started = time.perf_counter()
            masks = list(inputs.segment_boxes(boxes[:, :4]))
            self._times.aside("prompts", started)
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
