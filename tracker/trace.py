"""FrameTrace: every intermediate of one tracker step, as plain data. The contract with the viewer.

The tracker fills a FrameTrace only when asked (`GraspTracker(config, trace=True)`); with tracing off
none of this is built. Indices: `det_rows` and `det_index` are rows of the frame's input detections; track
columns are named by track id (the id the tracker reports, from 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from tracker.cloud_stats import CloudStats
from tracker.depth_units import DepthUnit

StageName = Literal["high", "low", "ocr"]
EventKind = Literal["birth", "death", "lost", "reupdated", "recovered"]

DETECTION_TIER_DROPPED = 0
DETECTION_TIER_LOW = 1
DETECTION_TIER_HIGH = 2

GEOMETRIC_CUES = ("iou2d", "mask_iou", "voxel_iou")
"""The cues that may gate and assign a stage: 2D box IoU, 2D mask IoU, voxel 3D IoU."""
GEOMETRIC_CUE = {"iou2d": "iou2d", "mask_iou": "mask_iou", "voxel": "voxel_iou"}
"""The geometric cue of each TrackerConfig.association."""
CUE_NAMES = (*GEOMETRIC_CUES, "direction", "appearance", "appearance_weight", "appearance_raw", "total")
"""Cue matrices a stage may carry. `total` is the similarity the solver maximises (its cost is -total);
`appearance_raw` is the similarity before appearance_needs_overlap zeroed it (only under that switch)."""
CUE_LABELS: dict[str, str] = {
    "iou2d": "2D IoU",
    "mask_iou": "mask IoU",
    "voxel_iou": "voxel IoU",
    "direction": "direction",
    "appearance": "appearance",
    "appearance_weight": "app. weight",
    "total": "total",
}
"""Display names of the cues, in display order (the direction cue is OCM in 2D, DOCM with depth)."""


@dataclass
class DetectionTrace:
    """The frame's detections as the stages saw them (arrays indexed by input row): each row's tier and
    what was measured on it, its depth, DANC occlusion and cloud.

    The recording logs them over the image (boxes with tier, depth and occlusion; masks painted by
    depth; clouds and voxels); the diff keeps all but the clouds to compare runs detection by detection:
    an ID switch's report names the detection's depth and occluder, and a frame where an object's
    detection was dropped (tier 0) is the "dropped" cause of a fragmentation.
    """

    boxes: np.ndarray
    """(N, 5) x1, y1, x2, y2, score."""
    tier: np.ndarray
    """(N,) int8: 2 = high (stage 1, may start a track), 1 = low (BYTE stage only), 0 = dropped."""
    depth: np.ndarray
    """(N,) mean depth inside each mask (NaN without depth or valid pixels)."""
    occlusion: np.ndarray
    """(N,) DANC occlusion score: max overlap with a nearer detection above occlusion_iou, else 0."""
    occluder: np.ndarray
    """(N,) input row of the nearer detection that gives the occlusion score, -1 if none."""
    clouds: list[np.ndarray] = field(default_factory=list)
    """Per row: (n, 3) float32 camera-frame point cloud (empty list when clouds are not built). Its
    occupied voxels on the display grid are tracker.voxels.voxel_indices(cloud, voxel_size), computed
    where they are shown (a full recording), not for every traced frame."""


@dataclass
class TrackTrace:
    """One track as the stages saw it, after this frame's prediction and before any update, and its
    state after the update (the posterior, when it survived the frame).

    The recording draws the predicted box, the covariance ellipsoid and the cloud, and plots the Kalman
    state; the diff keeps the predicted depth, the DANC scale and the occlusion, from which the causes of
    ID switches tell crossings at similar depth from crossings that depth separates.
    """

    track_id: int
    predicted_box: np.ndarray
    """(4,) x1, y1, x2, y2 of the predicted state."""
    state: np.ndarray
    """(7,) or (9,) predicted Kalman state [x, y, s, r, (d,) vx, vy, vs, (vd)]."""
    covariance: np.ndarray
    """Predicted covariance P, (7, 7) or (9, 9)."""
    noise_scale: float
    """DANC factor (1 + alpha * occlusion) applied to Q in this prediction (1 without DANC)."""
    occlusion: float
    """Occlusion score of the detection last matched to the track (the one that set noise_scale)."""
    age: int
    hit_streak: int
    time_since_update: int
    """Frames since the last match, counted after this frame's prediction (1 = matched last frame)."""
    last_observation: np.ndarray
    """(5,) last matched detection x1, y1, x2, y2, score (all -1 before the first match)."""
    cloud: np.ndarray
    """(n, 3) cloud used for the track in stages 1-2 (empty when not built); its voxels: see
    DetectionTrace.clouds."""
    posterior_state: np.ndarray | None = None
    """State after this frame's update (None when the track was deleted this frame)."""
    posterior_covariance: np.ndarray | None = None


@dataclass
class StageTrace:
    """One association stage (high, low = BYTE, ocr): the candidate pairs, every cue matrix, the gate and
    the decisions.

    Every cue is kept, not only the one that decided, so that the viewer shows why a pair won, the diff
    sets two runs' cues side by side pair by pair, and the causes of ID switches tell which stage took a
    detection and which cue tipped it (geometry, direction or appearance). `matches` is what
    grasp_viewer.decisions reads to know which stage took each detection.
    """

    name: StageName
    det_rows: np.ndarray
    """(R,) input detection rows, in the stage's row order."""
    track_ids: np.ndarray
    """(C,) track ids, in the stage's column order."""
    cues: dict[str, np.ndarray]
    """Cue name (see CUE_NAMES) -> (R, C) float64 matrix."""
    geometric_cue: str
    """Which cue gates this stage (one of GEOMETRIC_CUES)."""
    gate: np.ndarray
    """(R, C) bool: geometric cue >= iou_threshold (pairs the stage may keep)."""
    shortcut: bool
    """True when each row and column had at most one pair above threshold and the solver was skipped."""
    matches: np.ndarray
    """(K, 2) int64 [det_row, track_id] kept by the stage."""
    rejected: np.ndarray
    """(J, 2) int64 [det_row, track_id] assigned by the solver but below the gate."""


@dataclass
class TrackEvent:
    """Something that happened to a track this frame, in the order it happened: a birth, a death after
    max_age, lost (its first missed frame), reupdated (OC-SORT's ORU over a gap), recovered (matched by
    OCR on its last observation).

    The recording writes them as the frame's log lines; births tell grasp_viewer.decisions which
    detection started which track, which the diff and the causes of ID switches build on.
    """

    kind: EventKind
    track_id: int
    det_index: int = -1
    """Input detection row involved (-1 for none)."""
    detail: str = ""
    """Why, in words, for the log line (e.g. "ORU over 4 frames (3 missed)")."""


@dataclass
class FrameTrace:
    """Everything one tracker step did: the detections and tracks as the stages saw them, each stage's
    cues and decisions, the events and the outputs, as plain data.

    The tracker fills it only when tracing. The recording writer logs it, grasp_viewer.reader reads it
    back from a recording into these same types, and the diff and the causes of ID switches work on it
    either way, so a run and its recording explain a frame alike.
    """

    frame_index: int
    """The tracker step (1 for the first update), not the sequence's frame number."""
    voxel_size: float
    """Voxel edge used on this frame, in depth_unit (the configured value or the unit's default)."""
    detections: DetectionTrace
    tracks: list[TrackTrace]
    """Every track after this frame's prediction, in the tracker's order."""
    stages: list[StageTrace]
    """The stages in order: stage 1 always, BYTE and OCR when they had pairs to compare."""
    events: list[TrackEvent]
    """In the order they happened."""
    outputs: np.ndarray
    """(M, 7) the FrameResult rows: x1, y1, x2, y2, track_id, score, det_index."""
    depth_unit: DepthUnit = "m"
    """Unit of the frame's depth, and so of clouds and voxel_size."""
    clouds: CloudStats | None = None
    """The FrameResult's empty-cloud counts (None when the decisions used no clouds)."""

    def stage(self, name: StageName) -> StageTrace | None:
        return next((s for s in self.stages if s.name == name), None)

    def track(self, track_id: int) -> TrackTrace | None:
        return next((t for t in self.tracks if t.track_id == track_id), None)
