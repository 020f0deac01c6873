"""What the tracker measures on one frame: each detection's depth, cloud, pixel set (for mask IoU) and DANC
occlusion score, the tracks' clouds and pixel sets for the stages, and how good the clouds were
(CloudStats).

What the configuration needs is measured or the frame is refused; what only the trace would show is
measured when the frame carries its inputs and skipped otherwise, so tracing never changes which frames
are accepted or what is decided.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tracker.cloud_stats import CloudStats
from tracker.clouds import EMPTY_CLOUD, CloudSet, measure_objects
from tracker.config import TrackerConfig
from tracker.cues import iou2d, occlusion_scores
from tracker.frame import FrameInputs
from tracker.mask_iou import PixelSets
from tracker.masks import InstanceMask
from tracker.timing import StageTimes
from tracker.track import Track
from tracker.voxel_edge import frame_voxel_edge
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
    masks: PixelSets | None = None
    """One pixel set per input row (empty below the low threshold), when mask IoU is compared."""
    instance_masks: Sequence[InstanceMask] | None = None
    """The frame's masks by input row under mask projection (a track keeps its last one), else None."""

    @property
    def taking_part(self) -> np.ndarray:
        """The rows that take part in this frame (high and low), ascending."""
        return np.union1d(self.high_rows, self.low_rows)


class TrackShapes(NamedTuple):
    """The tracks' shapes a stage compares with the detections': clouds and pixel sets, one per track in
    the stage's order (None where neither the stage nor the trace uses them)."""

    clouds: CloudSet | None
    masks: PixelSets | None

    def subset(self, indices: np.ndarray) -> TrackShapes:
        return TrackShapes(
            None if self.clouds is None else self.clouds.subset(indices),
            None if self.masks is None else self.masks.subset(indices),
        )


ANOTHERS_SHARE = 0.5
"""A prompted mask with more than this share of its pixels in one matched detection's mask is that
detection's object, not the prompting track's."""


def own_or_empty(mask: InstanceMask, matched: Sequence[InstanceMask]) -> InstanceMask:
    """The mask a track's box prompted, or an empty mask where it is one of the `matched` detections'
    objects: a segmenter prompted with a lost track's last box returns the person who stands there now,
    whom an earlier stage has matched."""
    area = mask.area
    if area and any(mask.shared_pixels(other) > ANOTHERS_SHARE * area for other in matched):
        return InstanceMask.empty()
    return mask


UNBOUNDED_IMAGE = (1 << 30, 1 << 30)
"""The image shape a frame without a depth map or a stated size clips pixel sets to (none in effect)."""


class FrameMeasurer:
    """Measures one frame's objects for one configuration; the tracker makes one per update. The
    box-prompted segmenter's seconds go to `times` under "prompts": they are perception, not tracking."""

    def __init__(
        self,
        config: TrackerConfig,
        inputs: FrameInputs,
        *,
        tracing: bool,
        times: StageTimes,
        previous_edge: float | None = None,
    ) -> None:
        self.config = config
        self.inputs = inputs
        self.tracing = tracing
        self._previous_edge = previous_edge
        self.voxel_size = frame_voxel_edge(
            config, inputs.depth_unit, inputs.camera, np.empty(0), previous_edge
        )
        """Voxel edge used on this frame, in its depth unit (tracker.voxel_edge: the configured value, or
        chosen from the objects' depth once detections() has measured it)."""
        self.image_shape = inputs.image_shape or UNBOUNDED_IMAGE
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
        instance_masks = inputs.masks if cfg.projection == "mask" else None
        masks: PixelSets | None = None
        if cfg.needs_masks or (self.tracing and self._has_masks()):
            masks = PixelSets.of(
                boxes[rows, :4], self._detection_masks(rows), self.image_shape, cfg.cloud_stride
            ).placed(rows, count)
        if cfg.needs_depth:
            if inputs.depth is None:
                raise ValueError("this configuration needs a depth map for every frame; the frame has none")
            object_masks = self._detection_masks(rows)
            build_clouds = cfg.needs_clouds or (self.tracing and self._can_build_clouds())
        elif self.tracing and inputs.depth is not None and self._has_masks():
            object_masks = self._detection_masks(rows)
            build_clouds = self._can_build_clouds()
        else:
            high_rows, low_rows = self._skip_empty(high_rows, low_rows, None, masks)
            return MeasuredDetections(
                boxes,
                high_rows,
                low_rows,
                depths,
                None,
                occlusion,
                occluder,
                embeddings,
                pixels,
                masks,
                instance_masks,
            )
        assert inputs.depth is not None
        row_depths, row_clouds, row_pixels = measure_objects(
            inputs.depth,
            inputs.depth_unit,
            inputs.camera,
            boxes[rows, :4],
            object_masks,
            build_clouds=build_clouds,
            box_centre_principal_point=cfg.principal_point == "box_center",
            stride=cfg.cloud_stride,
        )
        depths[rows] = row_depths
        pixels[rows] = row_pixels
        self.voxel_size = frame_voxel_edge(
            cfg, inputs.depth_unit, inputs.camera, row_depths, self._previous_edge
        )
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
        high_rows, low_rows = self._skip_empty(high_rows, low_rows, clouds, masks)
        return MeasuredDetections(
            boxes,
            high_rows,
            low_rows,
            depths,
            clouds,
            occlusion,
            occluder,
            embeddings,
            pixels,
            masks,
            instance_masks,
        )

    def _skip_empty(
        self, high_rows: np.ndarray, low_rows: np.ndarray, clouds: CloudSet | None, masks: PixelSets | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Under empty_cloud 'skip', the rows without a shape of the deciding cue (a cloud for voxel IoU, a
        pixel for mask IoU) leave the frame: no match, no birth."""
        cfg = self.config
        if cfg.empty_cloud != "skip":
            return high_rows, low_rows
        if cfg.association == "voxel" and clouds is not None:
            has_shape = clouds.sizes > 0
        elif cfg.association == "mask_iou" and masks is not None:
            has_shape = masks.areas > 0
        else:
            return high_rows, low_rows
        return high_rows[has_shape[high_rows]], low_rows[has_shape[low_rows]]

    def track_shapes(
        self, tracks: Sequence[Track], predicted: np.ndarray, dets: MeasuredDetections
    ) -> TrackShapes:
        """Each track's cloud and pixel set for stages 1-2, where the stages or the trace use them."""
        cfg = self.config
        if not tracks:
            return TrackShapes(CloudSet.empty(), PixelSets.empty(0, cfg.cloud_stride))
        # The stages need shapes only when some detection will be compared with the tracks.
        has_dets = bool(dets.high_rows.size or (cfg.use_byte and dets.low_rows.size))
        clouds = (cfg.needs_clouds and has_dets) or (self.tracing and self._can_build_clouds())
        masks = (cfg.needs_masks and has_dets) or (self.tracing and self._has_masks())
        if cfg.track_cloud == "last_observed":
            return TrackShapes(
                CloudSet.from_list([t.last_cloud for t in tracks]) if clouds else None,
                self._last_masks(tracks, np.ones(len(tracks), bool)) if masks else None,
            )
        required = (cfg.needs_clouds or cfg.needs_masks) and has_dets
        if not required and cfg.projection == "mask" and self.inputs.segment_boxes is None:
            return TrackShapes(None, None)  # only the trace would use them, and there is no segmenter
        return self._shapes_for_boxes(predicted, clouds=clouds, masks=masks)

    def ocr_track_shapes(
        self,
        tracks: Sequence[Track],
        last_boxes: np.ndarray,
        dets: MeasuredDetections,
        matched_rows: Sequence[int],
    ) -> TrackShapes:
        """Each track's cloud and pixel set for OCR, where the stage or the trace uses them. A track never
        matched has no last observation (OC-SORT's placeholder), so no shape stands in for one.
        matched_rows: the detections matched earlier this frame, whose objects a prompted mask may not be
        (ocr_prompt_excludes_matched)."""
        cfg = self.config
        clouds = cfg.association == "voxel" or (self.tracing and self._can_build_clouds())
        masks = cfg.association == "mask_iou" or (self.tracing and self._has_masks())
        if cfg.ocr_track_cloud == "last_box_mask" and self.inputs.segment_boxes is None:
            # Only the trace would use them, and there is no segmenter to prompt.
            clouds, masks = clouds and cfg.association == "voxel", masks and cfg.association == "mask_iou"
        if not (clouds or masks):
            return TrackShapes(None, None)
        observed = last_boxes.sum(axis=1) >= 0
        if cfg.ocr_track_cloud == "last_observed":
            track_clouds = [
                t.last_cloud if seen else EMPTY_CLOUD for t, seen in zip(tracks, observed, strict=True)
            ]
            return TrackShapes(
                CloudSet.from_list(track_clouds) if clouds else None,
                self._last_masks(tracks, observed) if masks else None,
            )
        rows = np.flatnonzero(observed)
        taken: list[InstanceMask] = []
        if cfg.ocr_prompt_excludes_matched and dets.instance_masks is not None:
            taken = [dets.instance_masks[row] for row in matched_rows]
        prompted = self._shapes_for_boxes(last_boxes[rows], clouds=clouds, masks=masks, matched=taken)
        return TrackShapes(
            None if prompted.clouds is None else prompted.clouds.placed(rows, len(tracks)),
            None if prompted.masks is None else prompted.masks.placed(rows, len(tracks)),
        )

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

    def _last_masks(self, tracks: Sequence[Track], observed: np.ndarray) -> PixelSets:
        """The pixel set of each track's last matched (or birth) detection; empty where not observed."""
        boxes = np.array([t.last_mask_box for t in tracks]).reshape(-1, 4)
        rows = np.flatnonzero(observed)
        sets = PixelSets.of(
            boxes[rows], [tracks[i].last_mask for i in rows], self.image_shape, self.config.cloud_stride
        )
        return sets.placed(rows, len(tracks))

    def _shapes_for_boxes(
        self, boxes: np.ndarray, *, clouds: bool, masks: bool, matched: Sequence[InstanceMask] = ()
    ) -> TrackShapes:
        """Clouds and pixel sets of arbitrary boxes on this frame: box pixels, or the segmenter's masks for
        them (prompted once for both); a mask that is one of the `matched` detections' objects (most of
        its pixels in that detection's mask) is left empty."""
        cfg, inputs = self.config, self.inputs
        if boxes.shape[0] == 0:
            return TrackShapes(
                CloudSet.empty() if clouds else None, PixelSets.empty(0, cfg.cloud_stride) if masks else None
            )
        object_masks: list[InstanceMask | None] = [None] * boxes.shape[0]
        if cfg.projection == "mask":
            if inputs.segment_boxes is None:
                raise ValueError(
                    "a track's shape on this frame (track_cloud 'predicted_box_mask' or ocr_track_cloud "
                    "'last_box_mask') needs a box-prompted segmenter (segment_boxes)"
                )
            started = time.perf_counter()
            object_masks = list(inputs.segment_boxes(boxes[:, :4]))
            self._times.aside("prompts", started)
            if len(object_masks) != boxes.shape[0]:
                raise ValueError(f"segmenter returned {len(object_masks)} masks for {boxes.shape[0]} boxes")
            if matched:
                object_masks = [None if m is None else own_or_empty(m, matched) for m in object_masks]
        pixel_sets = (
            PixelSets.of(boxes[:, :4], object_masks, self.image_shape, cfg.cloud_stride) if masks else None
        )
        if not clouds:
            return TrackShapes(None, pixel_sets)
        assert inputs.depth is not None
        _, point_clouds, _ = measure_objects(
            inputs.depth,
            inputs.depth_unit,
            inputs.camera,
            boxes[:, :4],
            object_masks,
            build_clouds=True,
            box_centre_principal_point=cfg.principal_point == "box_center",
            stride=cfg.cloud_stride,
        )
        assert point_clouds is not None
        return TrackShapes(point_clouds, pixel_sets)
