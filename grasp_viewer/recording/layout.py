"""The recording's layout as plain names: where every entity lives, what identifies a GRASPTrack recording,
and how a recording's file is named while it is written. No Rerun import, so anything that only names
entities (links into the viewer, the report) needs no SDK.

The entity paths are the contract between the writer (writer.py) and the reader (reader.py); the
blueprint (blueprint.py) arranges them in the viewer. The layout (rerun-sdk 0.47; timeline `frame` = the
sequence's frame number, 1-based for MOT; "full mode" below means compact or full, not light):

    /                                       AnnotationContext: id t -> "track t" + stable colour (static)
    /world                                  ViewCoordinates.RDF (static); the camera is the world origin
    /world/camera                           Transform3D identity (static)
    /world/camera/image                     Pinhole(K, W, H) (static)
    /world/camera/image/rgb                 EncodedImage JPEG (full mode)
    /world/camera/image/masks               SegmentationImage u16: pixel = track id, on every mask_stride-th
                                            pixel with a static Transform3D scale (compact mode)
    /world/camera/image/detections          Boxes2D + AnyValues(boxes, tier, depth, occlusion, ...)
    /world/camera/image/predicted           Boxes2D: every live track's predicted box
    /world/camera/image/tracks              Boxes2D + AnyValues(track_id, box, score, det_index): outputs
    /world/camera/depth                     Pinhole(K / stride) (static): depth is stored strided
    /world/camera/depth/map                 EncodedDepthImage PNG-16 or DepthImage u16 (full mode)
    /world/camera/tracks/<id>/points        Points3D, the track's cloud (a display cloud in compact mode)
    /world/camera/tracks/<id>/voxels        Boxes3D, its occupied voxels (full mode)
    /world/camera/tracks/<id>/covariance    Ellipsoids3D, KF (x, y, d) 2-sigma in camera space
                                            (each cleared on the first frame without the track)
    /tracks/<id>/kf                         AnyValues: predicted and posterior state and covariance, ...
    /tracks/<id>/life                       StateChange at each change: tracked, lost, ended (a lane of
                                            the "track lives" view)
    /kf_plots/<quantity>/<id>               Scalars for the KF plots (depth, its sigma, centre sigma, DANC)
    /association/<stage>/<cue>              Tensor (detection x track) + AnyValues(det_rows, track_ids)
    /association/<stage>/matches            AnyValues: matches, solver pairs below the gate, gate, cues
    /association/<stage>/picture/...        each cue as a labelled picture with the decisions marked
                                            (picture_writer.py), the 2D views of the cost matrices
    /association/<stage>/table              TextDocument (Markdown): every cue matrix as numbers, with
                                            detection rows, track ids, matched and gated pairs marked
    /events                                 TextLog per event + AnyValues (kind, track_id, gt_id, ...)
    /summary                                AnyValues per frame: tracker frame, live track ids, stages
    properties                              grasp_viewer (layout, JSON of config/sequence/camera),
                                            config, sequence, camera, versions, end (status), and the
                                            caller's (run: preset/variant...; metrics, ...) via log_property
"""

from __future__ import annotations

from pathlib import Path

from tracker.io.atomic import stale_temporaries_of, temporary_target
from tracker.trace import GEOMETRIC_CUES

APPLICATION_ID = "grasptrack"
TOOL = "grasp-viewer"
LAYOUT_VERSION = 3
"""Bumped whenever entity paths or their components change; the reader refuses layouts it does not know
(READ_LAYOUTS). 2: events carry prev_match_frame (an ID switch's last match), which 1 only wrote into
the text. 3 (rerun-sdk 0.47): masks may be stored strided (mask_stride) under a scale transform, clouds
may be display clouds (display_clouds), a dead track's entities are cleared one by one, stages have cue
pictures, tracks have life states."""
READ_LAYOUTS = frozenset({2, 3})
"""The layouts the reader reads: 2 is what rerun-sdk 0.41 versions of this tool wrote."""

UNMATCHED_DETECTION_ID = 65535
"""Mask and box class id of a detection that no track took (uint16 max; track ids stay below it)."""

DEPTH_STORAGE_SCALE: dict[str, float] = {"m": 1000.0, "relative255": 256.0}
"""Stored uint16 steps per depth unit (the DepthImage `meter`): millimetres for metric depth; 1/256 of
a unit for relative depth in [0, 255], whose viewer readout is therefore in relative units, not metres."""

RESERVED_PROPERTIES = frozenset({"grasp_viewer", "config", "sequence", "camera", "versions", "end"})
"""Recording properties the writer owns; a caller's log_property may not use these names."""

TIMELINE = "frame"

WORLD = "/world"
CAMERA = "/world/camera"
IMAGE = "/world/camera/image"
RGB = f"{IMAGE}/rgb"
MASKS = f"{IMAGE}/masks"
DETECTIONS = f"{IMAGE}/detections"
PREDICTED = f"{IMAGE}/predicted"
TRACK_BOXES = f"{IMAGE}/tracks"
DEPTH_CAMERA = "/world/camera/depth"
DEPTH = f"{DEPTH_CAMERA}/map"
TRACKS_3D = "/world/camera/tracks"
TRACKS = "/tracks"
KF_PLOTS = "/kf_plots"
ASSOCIATION = "/association"
EVENTS = "/events"
SUMMARY = "/summary"
CLOUD_STATS = "/diagnostics/clouds"
"""Per frame: the depth-quality counts of the clouds the association used (voxel runs only)."""
DEPTH_QUALITY = "/diagnostics/depth_quality"
DEPTH_QUALITY_PLOTS = {
    "median_voxels": "median voxels per object",
    "degenerate_pairs": "% overlapping pairs at voxel IoU 0 or 1",
    "depth_valid": "% mask pixels with valid depth",
    "empty_clouds": "empty clouds (detections + tracks)",
}
"""Plotted per frame at DEPTH_QUALITY/<quantity> in voxel runs: is the voxel cue informative here?"""
PROPERTIES = "/__properties"
RUNS = "/runs"
"""Side-by-side recordings (grasp-viewer diff) hold each run's whole layout under RUNS/<run name>."""
MATRIX_TABLE = "table"
"""A stage's cue matrices as Markdown numbers (matrix_text), at association_path(stage, MATRIX_TABLE)."""
DIFF_LOG = "/diff"
"""A side-by-side recording's own events: the differences between its runs."""

KF_PLOT_QUANTITIES = {
    "depth": "KF depth d",
    "depth_sigma": "KF depth sigma",
    "position_sigma": "KF centre sigma (px)",
    "noise_scale": "DANC noise scale",
}
"""Plotted per track at KF_PLOTS/<quantity>/<id>: the state's depth, sqrt(P_dd), sqrt((P_xx + P_yy) / 2)
and the DANC factor on Q (1 + alpha * occlusion, so it also shows the occlusion score). Depth plots
exist only with the 9-d depth state."""

PICTURE = "picture"
"""A stage's cue pictures (picture_writer.py), at association_path(stage, PICTURE)."""
FIRST_STAGE_CUES = ("total", *GEOMETRIC_CUES, "direction", "appearance")
"""Stage-1 cue views, the decisive total first, and the cues drawn as pictures (the appearance weight
only scales appearance: its numbers are in the table)."""


TRACK_PARTS = ("points", "voxels", "covariance")
"""The entities under track_path(id) in a full recording; a light one has the covariance only."""
LIGHT_TRACK_PARTS = ("covariance",)


def track_path(track_id: int) -> str:
    """The camera-frame subtree of a track (points, voxels, covariance), cleared when the track is gone."""
    return f"{TRACKS_3D}/{track_id}"


def kf_path(track_id: int) -> str:
    """A track's Kalman filter values (state, covariance, DANC scale, ...) over its life."""
    return f"{TRACKS}/{track_id}/kf"


def life_path(track_id: int) -> str:
    """A track's life states (tracked, lost) over time, for the viewer's lanes (track_lives.py)."""
    return f"{TRACKS}/{track_id}/life"


def association_path(stage: str, name: str) -> str:
    """A stage's cue matrix (`name` a cue) or its decisions (`name` = "matches")."""
    return f"{ASSOCIATION}/{stage}/{name}"


def run_root(name: str) -> str:
    """Where a run's entities live in a side-by-side recording."""
    return f"{RUNS}/{name}"


PARTIAL_SUFFIX = ".partial"
"""Ends the name of a recording still being written (or left by a killed writer)."""


def recording_file(path: Path | str) -> Path:
    """The recording a file is, or was being written as: `X.rrd` for `X.rrd.<pid>-<token>.partial` (and for
    `X.rrd.partial`, the fixed name older versions used); any other path as it is."""
    path = Path(path)
    target = temporary_target(path, suffix=PARTIAL_SUFFIX, hidden=False)
    if target is None and path.name.endswith(PARTIAL_SUFFIX):
        target = path.with_name(path.name.removesuffix(PARTIAL_SUFFIX))
    return path if target is None else target


def remove_stale_partials(path: Path) -> None:
    """Remove the partial files that killed writers left for `path`: a complete recording stands there
    now (a live writer's partial file stays)."""
    for stale in stale_temporaries_of(path, suffix=PARTIAL_SUFFIX, hidden=False):
        stale.unlink(missing_ok=True)
