"""The viewer blueprint embedded in each recording: it arranges the entities of layout.py so that opening a
recording shows everything without a click (rerun-notes §6): the camera image with masks and boxes, the
depth map, the 3D camera-frame scene, the cost matrices as labelled pictures, the KF plots and the
event log, on the `frame` timeline.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import rerun.blueprint as rrb

from grasp_viewer.recording.cue_pictures import cue_range
from grasp_viewer.recording.layout import (
    DEPTH_CAMERA,
    DEPTH_QUALITY,
    DEPTH_QUALITY_PLOTS,
    DIFF_LOG,
    EVENTS,
    FIRST_STAGE_CUES,
    IMAGE,
    KF_PLOT_QUANTITIES,
    KF_PLOTS,
    MATRIX_TABLE,
    PICTURE,
    TIMELINE,
    TRACKS,
    WORLD,
    association_path,
    run_root,
)
from tracker.trace import GEOMETRIC_CUE


def _range_text(cue: str, config: Mapping[str, Any]) -> str:
    lo, hi = cue_range(cue, config)
    return f"{lo:.3g} to {hi:.3g}"


def _cost_views(config: Mapping[str, Any], root: str = "", title: str = "") -> list[rrb.View]:
    """Per stage and cue, a 2D view of its picture (picture_writer.py: track ids over the columns,
    detection rows beside the rows, values in the cells, the colour scale fixed per cue and named in
    the title, the decisions framed); after each stage's pictures, its numbers tab."""
    geometric = GEOMETRIC_CUE[config.get("association", "iou2d")]
    stages = [("high", cue) for cue in FIRST_STAGE_CUES]
    later = ["low", "ocr"] if config.get("use_byte") else ["ocr"]
    stages += [(stage, geometric) for stage in later]
    pictures: list[rrb.View] = [
        rrb.Spatial2DView(
            name=f"{title}{stage} · {cue} ({_range_text(cue, config)})",
            origin=root + association_path(stage, PICTURE),
            contents=[f"+ $origin/{cue}/**", "+ $origin/axes", "+ $origin/matched", "+ $origin/rejected"],
            background=[18, 18, 18],
        )
        for stage, cue in stages
    ]
    # The numbers beside the pictures: each stage's matrices as text, after its pictures.
    numbers = [
        rrb.TextDocumentView(
            name=f"{title}{stage} · numbers", origin=root + association_path(stage, MATRIX_TABLE)
        )
        for stage in ["high", *later]
    ]
    return pictures[: len(FIRST_STAGE_CUES)] + numbers[:1] + pictures[len(FIRST_STAGE_CUES) :] + numbers[1:]


def _lives_view(root: str = "", title: str = "") -> rrb.View:
    """A lane per track: tracked in its colour, lost (predicted only) in grey, from birth to death."""
    # Every entity below /tracks: the view draws the StateChange ones (life), not the KF values.
    return rrb.StateTimelineView(name=f"{title}track lives", origin=root + TRACKS)


def default_blueprint(*, with_images: bool, config: Mapping[str, Any]) -> rrb.Blueprint:
    """The layout: images and 3D on the left and middle, cost matrices below, plots and events right.

    with_images: the recording has rgb/depth/masks/clouds (full mode); config: TrackerConfig.to_dict(),
    to pick the geometric cue of the later stages and whether the BYTE stage exists.
    """
    camera_view = rrb.Spatial2DView(name="camera: masks, detections, tracks", origin=IMAGE)
    left: list[rrb.View] = [camera_view]
    if with_images:
        left.append(rrb.Spatial2DView(name="depth", origin=DEPTH_CAMERA))
    scene = rrb.Spatial3DView(
        name="3D, camera frame: clouds, voxels, KF 2-sigma",
        origin=WORLD,
        # A depth image under a Pinhole is back-projected in 3D views and would bury the scene.
        contents=["+ $origin/**", f"- {DEPTH_CAMERA}/**"],
        # Above and behind the camera, looking down the optical axis (RDF: -y is up).
        eye_controls=rrb.EyeControls3D(
            position=[1.5, -3.0, -2.0], look_target=[0.0, 0.5, 7.0], eye_up=[0.0, -1.0, 0.0]
        ),
    )
    plots = [
        rrb.TimeSeriesView(name=title, origin=f"{KF_PLOTS}/{quantity}")
        for quantity, title in KF_PLOT_QUANTITIES.items()
        if quantity not in ("depth", "depth_sigma") or config.get("depth_state")
    ]
    if config.get("association") == "voxel":
        plots += [
            rrb.TimeSeriesView(name=title, origin=f"{DEPTH_QUALITY}/{quantity}")
            for quantity, title in DEPTH_QUALITY_PLOTS.items()
        ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left, row_shares=[3, 2][: len(left)]),
            rrb.Vertical(scene, rrb.Tabs(*_cost_views(config)), row_shares=[1, 1]),
            rrb.Vertical(
                rrb.Tabs(*plots),
                rrb.Tabs(rrb.TextLogView(name="events", origin=EVENTS), _lives_view()),
                row_shares=[1, 1],
            ),
            column_shares=[4, 4, 3],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )


def side_by_side_blueprint(configs: Mapping[str, Mapping[str, Any]], *, with_images: bool) -> rrb.Blueprint:
    """One column per run (camera view over its depth and 3D tabs, its cost matrices, its events), the
    runs in the order given, and a narrow column with the differences between them (DIFF_LOG).

    configs: run name -> TrackerConfig.to_dict() of that run (for the stages and cues it shows).
    """
    columns = []
    for name, config in configs.items():
        root, title = run_root(name), f"{name}: "
        views: list[rrb.View] = [rrb.Spatial2DView(name=f"{title}camera", origin=root + IMAGE)]
        if with_images:
            views.append(rrb.Spatial2DView(name=f"{title}depth", origin=root + DEPTH_CAMERA))
        views.append(
            rrb.Spatial3DView(
                name=f"{title}3D",
                origin=root + WORLD,
                contents=["+ $origin/**", f"- {root}{DEPTH_CAMERA}/**"],
            )
        )
        columns.append(
            rrb.Vertical(
                rrb.Tabs(*views),
                rrb.Tabs(*_cost_views(config, root, title)),
                rrb.Tabs(
                    rrb.TextLogView(name=f"{title}events", origin=root + EVENTS), _lives_view(root, title)
                ),
                row_shares=[3, 4, 2],
            )
        )
    differences = rrb.TextLogView(name="differences between the runs", origin=DIFF_LOG)
    return rrb.Blueprint(
        rrb.Horizontal(*columns, differences, column_shares=[5] * len(columns) + [2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )
