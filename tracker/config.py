"""TrackerConfig: every knob of the tracker, with the paper's (or OC-SORT's) defaults, and named presets.

Each choice the GRASPTrack paper leaves open is a named field here, with its default documented; the
presets are `ocsort` (exactly the reference OC-SORT tracker) and `grasptrack` (the paper). Ablation
rows are derived from a preset with `dataclasses.replace`, so every deviation is a named switch.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from typing import Any, Literal

Association = Literal["iou2d", "mask_iou", "voxel"]
Projection = Literal["mask", "box"]
VoxelGrid = Literal["pair", "global"]
PrincipalPoint = Literal["camera", "box_center"]
TrackCloudSource = Literal["predicted_box_mask", "last_observed"]
OcrCloudSource = Literal["last_observed", "last_box_mask"]
OcclusionTest = Literal["iou2d", "voxel"]
EmptyCloud = Literal["iou2d", "zero", "skip"]

MIN_VOXEL_SIZE = 1e-4
"""Below a tenth of a millimetre (or 1/2550 of the relative range) voxels only split single points."""
MAX_VOXEL_SIZE = 1e4
"""Above 10 km (or 40 times the relative range) every cloud is one voxel; larger values overflow the grids."""


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings. Thresholds on scores are strict (score > threshold), as in OC-SORT."""

    # --- OC-SORT core -------------------------------------------------------------------------------
    det_thresh: float = 0.6
    """High-score threshold: detections with score > det_thresh enter stage 1 and may start tracks."""
    low_score_thresh: float = 0.1
    """Low-score threshold: low_score_thresh < score < det_thresh enter the BYTE stage only."""
    iou_threshold: float = 0.3
    """Gate on the stage's geometric cue (2D IoU or voxel IoU): a pair below it is never matched."""
    max_age: int = 30
    """Frames a track survives without a match before it is deleted (deleted when unmatched > max_age)."""
    min_hits: int = 3
    """Consecutive matches before a track is reported (in frames 1..min_hits every matched track is)."""
    delta_t: int = 3
    """Look-back in frames for the observation that defines a track's motion direction."""
    inertia: float = 0.2
    """Weight of the motion-direction consistency cost (OC-SORT's vdc_weight), times the detection score."""
    use_byte: bool = False
    """Run the BYTE stage: low-score detections against the still unmatched predicted tracks."""

    # --- GRASPTrack components ----------------------------------------------------------------------
    association: Association = "iou2d"
    """Geometric cue of every stage: 2D box IoU, 2D IoU of the objects' masks (the pixels their clouds are
    built from: the control for what depth adds), or voxel 3D IoU of the objects' point clouds."""
    depth_state: bool = False
    """9-d Kalman state [x, y, s, r, d, vx, vy, vs, vd] with the object's mean mask depth d. The filtered
    depth is the track's depth wherever one is needed: DOCM measures a track's own motion direction and
    its look-back point with it (smoothed, so a target approaching or receding keeps a steady 3D
    direction), and a track without a detection this frame is tested for occlusion at its predicted box
    and depth (an occluded track gets DANC's noise scale for the gap). Off: raw mask depths in DOCM, and
    only detections are tested for occlusion."""
    docm: bool = False
    """Direction consistency from 3D displacements (u, v, d) instead of OC-SORT's 2D (u, v)."""
    danc: bool = False
    """Depth-aware adaptive noise compensation: process noise grows with the matched detection's occlusion."""
    occlusion_alpha: float = 3.0
    """DANC: the process noise for the next prediction is (1 + occlusion_alpha * occlusion) * Q."""
    occlusion_iou: float = 0.6
    """DANC: detection i is occluded by j when IoU(i, j) > occlusion_iou and j is nearer."""
    appearance: bool = False
    """Add the ReID cosine similarity to the stage-1 cost (switched off for frames without embeddings)."""
    appearance_weight: float = 2.2
    """Base weight of the appearance term (DiffMOT's w_assoc_emb)."""
    appearance_aw_param: float = 1.7
    """Cap of Deep OC-SORT's adaptive-weight bonus (top-1 minus top-2 similarity, per row and column)."""
    embedding_ema_alpha: float = 0.95
    """Deep OC-SORT's fixed EMA factor; a low-confidence detection moves the track embedding less."""
    projection: Projection = "mask"
    """Pixels back-projected into a detection's cloud: the instance mask, or the whole box (ablation)."""
    voxel_size: float | None = None
    """Voxel edge length in the depth's unit; None: chosen per frame (tracker.voxel_edge): 0.4 for relative
    [0, 255] depth (the paper), and for metres the edge that spans voxel_footprint_px pixels at the
    median depth of the frame's objects."""
    voxel_footprint_px: float = 3.0
    """With voxel_size none and metric depth: the pixels a voxel edge spans at the median depth of the
    frame's objects (edge = footprint x depth / fx), so the voxel cue means the same at every resolution."""
    voxel_grid: VoxelGrid = "pair"
    """Voxel grid anchor: per pair at the min corner of both clouds (paper), or one global grid (each cloud
    voxelised once: faster only where most pairs overlap)."""
    cloud_stride: int = 1
    """Pixels of a cloud (and of its mean depth): every cloud_stride-th image row and column, on one lattice
    from pixel (0, 0) shared by all objects of all frames; 1 = every valid mask pixel (the paper)."""
    empty_cloud: EmptyCloud = "iou2d"
    """A pair whose detection or track cloud is empty (empty mask, or no valid depth under it; for mask
    IoU: an empty mask): `iou2d` takes the pair's 2D box IoU as its geometric cue (the box is the only
    geometry known); `zero` keeps the cue 0 (the formula read literally: the detection cannot match and
    starts a new track); `skip` leaves such a detection out of association and birth for the frame.
    Voxel and mask association only."""

    # --- choices the paper leaves open (DESIGN.md table) ---------------------------------------------
    principal_point: PrincipalPoint = "camera"
    """Principal point of back-projection: the camera's (cx, cy), or the box centre (the paper's formula)."""
    track_cloud: TrackCloudSource = "predicted_box_mask"
    """Track cloud (and mask) in stages 1-2: the mask prompted by the track's predicted box on this frame,
    or the last observed cloud (and mask)."""
    ocr_track_cloud: OcrCloudSource = "last_box_mask"
    """Track cloud (and mask) in OCR: a mask prompted on the track's last observed box on this frame, its
    cloud from this frame's depth (the paper's "boxes from the detector and tracker on I_t"; measured
    better, README), or the last observed cloud (and mask), from another frame's depth."""
    ocr_prompt_excludes_matched: bool = True
    """With ocr_track_cloud last_box_mask: a prompted mask that is a detection matched earlier this frame
    (more than half of its pixels in that detection's mask) leaves the track without a shape (the
    empty_cloud rule: box IoU by default). Where another person now stands in a lost track's last
    observed box the segmenter returns that person, whom stage 1 has already matched."""
    occlusion_test: OcclusionTest = "iou2d"
    """DANC occlusion overlap: 2D box IoU (default) or voxel IoU between detections."""
    docm_depth_scale: float = 1.0
    """DOCM: depth displacement is multiplied by this before the cosine (1.0 = raw (u, v, d), the paper)."""
    appearance_needs_overlap: bool = False
    """Zero the appearance term where the geometric cue is 0. Off, as in Deep OC-SORT (where that line is
    commented out) and DiffMOT; the gate on the geometric cue still rejects such pairs after assignment."""

    # --- Kalman noise of the depth channel (in the depth unit) -------------------------------------
    kf_depth_p0: float = 10.0
    """Initial variance of d (OC-SORT's position-like P0)."""
    kf_depth_velocity_p0: float = 1e4
    """Initial variance of vd (OC-SORT's velocity-like P0)."""
    kf_depth_q: float = 1.0
    """Process variance of d per frame."""
    kf_depth_velocity_q: float = 0.01
    """Process variance of vd per frame."""
    kf_depth_r: float = 1.0
    """Measurement variance of d."""

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{item.name} must be finite, got {value}")
        for name in (
            "det_thresh",
            "low_score_thresh",
            "iou_threshold",
            "occlusion_iou",
            "embedding_ema_alpha",
        ):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if self.low_score_thresh > self.det_thresh:
            raise ValueError(f"low_score_thresh {self.low_score_thresh} exceeds det_thresh {self.det_thresh}")
        for name in ("max_age", "min_hits", "delta_t", "cloud_stride"):
            if getattr(self, name) < (0 if name in ("max_age", "min_hits") else 1):
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in (
            "occlusion_alpha",
            "inertia",
            "appearance_weight",
            "appearance_aw_param",
            "docm_depth_scale",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")
        for name in (
            "voxel_size",
            "kf_depth_p0",
            "kf_depth_velocity_p0",
            "kf_depth_q",
            "kf_depth_velocity_q",
            "kf_depth_r",
        ):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.voxel_size is not None and not MIN_VOXEL_SIZE <= self.voxel_size <= MAX_VOXEL_SIZE:
            raise ValueError(
                f"voxel_size must be between {MIN_VOXEL_SIZE} and {MAX_VOXEL_SIZE:g}, got {self.voxel_size:g}"
            )
        if not 0.1 <= self.voxel_footprint_px <= 1000:
            footprint = self.voxel_footprint_px
            raise ValueError(f"voxel_footprint_px must be between 0.1 and 1000, got {footprint:g}")
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {sorted(allowed)}, got {getattr(self, name)!r}")

    @property
    def needs_depth(self) -> bool:
        """Whether frames must carry a depth map (and a camera, for clouds)."""
        return self.depth_state or self.docm or self.danc or self.needs_clouds

    @property
    def needs_masks(self) -> bool:
        """Whether the objects' pixel sets are compared (mask IoU association)."""
        return self.association == "mask_iou"

    @property
    def needs_clouds(self) -> bool:
        """Whether per-object point clouds are built (voxel association or voxel occlusion test)."""
        return self.association == "voxel" or (self.danc and self.occlusion_test == "voxel")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrackerConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown tracker config fields: {', '.join(unknown)}")
        return cls(**values)

    def replace(self, **changes: Any) -> TrackerConfig:
        return dataclasses.replace(self, **changes)


_CHOICES: dict[str, set[str]] = {
    "association": {"iou2d", "mask_iou", "voxel"},
    "projection": {"mask", "box"},
    "voxel_grid": {"pair", "global"},
    "principal_point": {"camera", "box_center"},
    "track_cloud": {"predicted_box_mask", "last_observed"},
    "ocr_track_cloud": {"last_observed", "last_box_mask"},
    "occlusion_test": {"iou2d", "voxel"},
    "empty_cloud": {"iou2d", "zero", "skip"},
}

OCSORT = TrackerConfig()
"""The reference OC-SORT tracker (noahcao/OC_SORT: det_thresh 0.6, IoU 0.3, max_age 30, min_hits 3)."""

GRASPTRACK = TrackerConfig(
    use_byte=True,
    association="voxel",
    depth_state=True,
    docm=True,
    danc=True,
    appearance=True,
)
"""GRASPTrack as the paper describes it: BYTE stages 0.6/0.1, voxel IoU 0.4, DANC alpha 3, DOCM, ReID."""

PRESETS: dict[str, TrackerConfig] = {"ocsort": OCSORT, "grasptrack": GRASPTRACK}


def preset(name: str) -> TrackerConfig:
    """The named preset; raises ValueError naming the known presets."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None
