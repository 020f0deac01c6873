"""The paper's ablation studies as data: named rows, each a set of TrackerConfig changes to GRASPTrack.

Every row is `GRASPTRACK.replace(**row.changes)`, so what a row switches is exactly its `changes`:

components (the paper's component table, rows in its order, after the two baselines it may start from):
  OC-SORT                     the reference OC-SORT, BYTE off: the paper's baseline row (52.1 HOTA, 35.3
                              AssA, 51.6 IDF1 on DanceTrack val are OC-SORT's published no-BYTE figures).
  baseline                    association iou2d, appearance, DANC, DOCM and the depth state off: OC-SORT
                              with BYTE, no depth cue and no appearance; every row below keeps BYTE's two
                              stages on, as GRASPTrack does.
  +appearance                 baseline + appearance (ReID cosine in stage 1).
  +appearance+voxel IoU       + association voxel (voxel 3D IoU replaces 2D IoU in every stage).
  +appearance+DANC            + DANC with the 9-d depth state (the paper introduces the extended state as
                              part of DANC).
  +appearance+voxel IoU+DANC  both.
  all                         GRASPTrack: no changes (the above plus DOCM).
overview (the real-footage table of the README): the presets side by side with the component rows
  ocsort                      the reference OC-SORT (GRASPTrack's six switches off).
  grasptrack iou2d            GRASPTrack with association iou2d.
  grasptrack                  GRASPTrack (voxel IoU), then the component rows above, named as there.
cues (what the 3D lift adds beyond the mask; GRASPTrack with each geometric cue, on one perception):
  box IoU                     association iou2d.
  mask IoU                    association mask_iou: the 2D IoU of the masks the clouds are built from.
  voxel IoU                   association voxel (GRASPTrack): voxel IoU minus mask IoU is what depth adds.
  voxel IoU, box projection   + projection box: clouds of whole boxes (the paper's ablation).
  voxel IoU, box centre       + principal_point box_center: the paper's back-projection formula read
                              literally (every cloud relative to its own box).
ocr-cloud (which track shape OCR compares with, per geometric cue):
  box IoU                     association iou2d (OC-SORT's OCR on the last observed box).
  voxel, last observed        voxel IoU with the cloud of the track's last match (another frame's depth).
  voxel, last box now         voxel IoU with the last observed box's mask prompted on this frame, left
                              empty where it is a detection matched earlier this frame (the default).
  voxel, last box now, matched kept
                              the same prompt taken as it is (ocr_prompt_excludes_matched off).
  mask, last observed         mask IoU with the mask of the track's last match.
  mask, last box now          mask IoU with the last observed box's mask prompted on this frame, left
                              empty where it is a matched detection's (the default).
  mask, last box now, matched kept
                              the same prompt taken as it is.
voxel-size         the default edge (voxel_size none: the paper's 0.4 for relative depth, the footprint rule
                   for metres, tracker.voxel_edge) beside voxel_size 0.02 .. 1.0 in the depth's unit.
voxel-footprint    voxel_footprint_px 1 .. 16: the rule's pixels at the objects' depth (metric depth).
occlusion-alpha    occlusion_alpha 1, 2, 3, 4, 5 (default: 3).
projection         projection mask (default) vs box.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from tracker.config import GRASPTRACK, TrackerConfig
from tracker.depth_units import DEFAULT_VOXEL_SIZE

PlotKind = Literal["bars", "lines"]


@dataclass(frozen=True)
class AblationRow:
    """One row of a study: its label and the fields it changes in GRASPTrack."""

    name: str
    changes: Mapping[str, Any] = field(default_factory=dict)

    @property
    def config(self) -> TrackerConfig:
        return GRASPTRACK.replace(**self.changes)


@dataclass(frozen=True)
class Study:
    """A table of rows; `reference` names the row the plot marks (the baseline, or GRASPTrack's default)."""

    name: str
    title: str
    rows: tuple[AblationRow, ...]
    reference: str
    plot: PlotKind
    varied: str | None = None
    """The one TrackerConfig field the rows vary (line plots put it on the x axis); None for components."""
    notes: Mapping[str, str] = field(default_factory=dict)
    """Row name -> what the row is besides its value (e.g. which depth unit's default it is)."""

    def row(self, name: str) -> AblationRow:
        for row in self.rows:
            if row.name == name:
                return row
        raise KeyError(name)


_BASELINE: dict[str, Any] = {
    "association": "iou2d",
    "appearance": False,
    "danc": False,
    "docm": False,
    "depth_state": False,
}


_OCSORT_CHANGES: dict[str, Any] = {
    "use_byte": False,
    "association": "iou2d",
    "depth_state": False,
    "docm": False,
    "danc": False,
    "appearance": False,
}
"""GRASPTrack's switches back to OC-SORT: GRASPTRACK.replace(**these) is the ocsort preset."""


def _components() -> Study:
    appearance = {**_BASELINE, "appearance": True}
    danc = {"danc": True, "depth_state": True}
    rows = (
        AblationRow("OC-SORT", _OCSORT_CHANGES),
        AblationRow("baseline", _BASELINE),
        AblationRow("+appearance", appearance),
        AblationRow("+appearance+voxel IoU", {**appearance, "association": "voxel"}),
        AblationRow("+appearance+DANC", {**appearance, **danc}),
        AblationRow("+appearance+voxel IoU+DANC", {**appearance, "association": "voxel", **danc}),
        AblationRow("all", {}),
    )
    return Study("components", "GRASPTrack components", rows, reference="OC-SORT", plot="bars")


def _overview() -> Study:
    presets = (
        AblationRow("ocsort", _OCSORT_CHANGES),
        AblationRow("grasptrack iou2d", {"association": "iou2d"}),
        AblationRow("grasptrack", {}),
    )
    components = tuple(row for row in _components().rows if row.name not in ("OC-SORT", "all"))
    return Study("overview", "OC-SORT, GRASPTrack and its components", presets + components, "ocsort", "bars")


def _one_field(
    name: str,
    title: str,
    field_name: str,
    values: tuple[Any, ...],
    plot: PlotKind,
    reference: Any = None,
    notes: Mapping[str, str] | None = None,
) -> Study:
    """Rows that vary one field of GRASPTrack; the reference row holds GRASPTrack's own value (or the
    given one, for a field whose default depends on the input)."""
    rows = tuple(AblationRow(str(value), {field_name: value}) for value in values)
    marked = str(getattr(GRASPTRACK, field_name) if reference is None else reference)
    return Study(name, title, rows, reference=marked, plot=plot, varied=field_name, notes=dict(notes or {}))


def _cues() -> Study:
    voxel = {"association": "voxel"}
    rows = (
        AblationRow("box IoU", {"association": "iou2d"}),
        AblationRow("mask IoU", {"association": "mask_iou"}),
        AblationRow("voxel IoU", voxel),
        AblationRow("voxel IoU, box projection", {**voxel, "projection": "box"}),
        AblationRow("voxel IoU, box centre", {**voxel, "principal_point": "box_center"}),
    )
    return Study("cues", "Geometric cue: what the 3D lift adds beyond the mask", rows, "voxel IoU", "bars")


def _ocr_cloud() -> Study:
    """Per shape cue: the last observed shape, the last box prompted on this frame, left empty where
    the mask is a detection matched earlier this frame (the default), and the same prompt as it is."""
    sources = (
        ("last observed", {"ocr_track_cloud": "last_observed"}),
        ("last box now", {"ocr_track_cloud": "last_box_mask"}),
        (
            "last box now, matched kept",
            {"ocr_track_cloud": "last_box_mask", "ocr_prompt_excludes_matched": False},
        ),
    )
    rows = (
        AblationRow("box IoU", {"association": "iou2d"}),
        *(
            AblationRow(f"{name}, {label}", {"association": cue, **source})
            for name, cue in (("voxel", "voxel"), ("mask", "mask_iou"))
            for label, source in sources
        ),
    )
    return Study("ocr-cloud", "OCR's track shape", rows, "box IoU", "bars")


def _voxel_size() -> Study:
    """The fixed edges beside the default rule (voxel_size none: the paper's 0.4 for relative depth, the
    footprint rule for metres), which is the reference."""
    fixed = _one_field(
        "voxel-size",
        "Voxel size (in the depth's unit)",
        "voxel_size",
        (0.02, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0),
        "lines",
        notes={str(DEFAULT_VOXEL_SIZE["relative255"]): "the paper's"},
    )
    default = AblationRow("default", {"voxel_size": None})
    notes = {**fixed.notes, "default": "voxel_size none"}
    return dataclasses.replace(fixed, rows=(default, *fixed.rows), reference="default", notes=notes)


STUDIES: dict[str, Study] = {
    study.name: study
    for study in (
        _components(),
        _overview(),
        _cues(),
        _ocr_cloud(),
        _voxel_size(),
        _one_field(
            "voxel-footprint",
            "Voxel footprint at the objects' depth (pixels; metric depth, voxel_size none)",
            "voxel_footprint_px",
            (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0),
            "lines",
        ),
        _one_field(
            "occlusion-alpha", "DANC occlusion alpha", "occlusion_alpha", (1.0, 2.0, 3.0, 4.0, 5.0), "lines"
        ),
        _one_field("projection", "Point-cloud projection", "projection", ("mask", "box"), "bars"),
    )
}


def study(name: str) -> Study:
    """The named study; raises ValueError naming the known studies."""
    try:
        return STUDIES[name]
    except KeyError:
        raise ValueError(f"unknown study {name!r}; known: {', '.join(STUDIES)}") from None
