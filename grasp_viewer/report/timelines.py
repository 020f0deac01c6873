"""The report's pictures of the runs over the frames, inline SVG: identity timelines and switches per 50
frames.

An identity timeline is a ground-truth object's lanes, one per run, one above the other so that the runs
read side by side; x is the frame. A lane is coloured by the track that covered the object at each frame
(CLEAR's matches; the viewer's colour of each track id, the id written where the stretch is wide
enough), hatched where the object was present but no track matched it (a miss), and left blank where
the object is not in the ground truth. Each ID switch is a triangle above its lane at its frame, each
fragmentation (tracked again after a gap) a dot in it, coloured by cause; each marker's tooltip says
what happened and its link leads to its row of the switch or fragmentation table. Objects with a switch
or a fragmentation come first, the others under a <details>.

Lanes are drawn run-length encoded (IdentitySegments: one rectangle per stretch of frames with one
state, never one per frame), so a long sequence stays a small page.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from grasp_viewer.recording.scene_geometry import track_colors
from grasp_viewer.report.html import escape
from grasp_viewer.report.rows import (
    UNKNOWN_CAUSE,
    RowFilter,
    filter_label,
    fragment_row_id,
    switch_cause,
    switch_row_id,
)
from grasp_viewer.triage.model import CAUSES, REASONS, DiffReport
from tracker.trace import CUE_LABELS

MISSED = -1
"""IdentitySegments' track id of a miss: the object is present, no track matched it."""
BIN_FRAMES = 50
"""Frames per bar group of the switches chart."""

# Qualitative palettes (CARTO Bold for the switch causes, ColorBrewer Dark2 for the fragmentation
# causes): zip(strict=True) fails at import should a cause be added without a colour.
CAUSE_PALETTE = ["#7f3c8d", "#11a579", "#3969ac", "#f2b701", "#e73f74", "#80ba5a", "#e68310", "#008695"]
CAUSE_PALETTE += ["#cf1c90", "#f97b72", "#4b4b8f", "#a5aa99", "#555555"]
CAUSE_COLOURS = dict(zip([*CAUSES, UNKNOWN_CAUSE], CAUSE_PALETTE, strict=True))
REASON_COLOURS = dict(
    zip(REASONS, ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02"], strict=True)
)
RUN_COLOURS = ("#4e79a7", "#f28e2b", "#59a14f")
"""The switches chart's colour of each run, in the runs' order (a diff has two or three)."""

PLOT_WIDTH = 1100
"""Pixels of the frame axis of a timeline."""
AXIS_HEIGHT = 18
MARK_BAND = 7
"""Pixels above each lane for its switches' triangles."""
LANE_HEIGHT = 12
LANE_GAP = 1
GROUP_GAP = 8
"""Pixels between one object's lanes and the next object's."""
CHAR_WIDTH = 6.2
"""Pixels of a character of the 10 px labels (to size the label column, and the track ids)."""

TIMELINE_STYLE = """
svg.timeline, svg.bars { display: block; max-width: 100%; height: auto; font-size: 10px; }
svg text { pointer-events: none; } svg .gt { font-weight: bold; } svg .run { fill: #555; }
svg .lane-bg { fill: #f1f1f1; } svg .id { text-anchor: middle; fill: #111; }
svg .grid { stroke: #000; stroke-opacity: .08; } svg .tick { fill: #666; text-anchor: middle; }
svg .marker path, svg .marker circle { stroke: #222; stroke-width: .7; } svg .marker .cut { stroke-width: 2; }
svg a.marker:hover path, svg a.marker:hover circle { stroke-width: 1.5; }
.legend { font-size: 12px; margin: 4px 0 8px; } .legend > span { margin-right: 14px; white-space: nowrap; }
.chip { display: inline-block; width: 18px; height: 10px; vertical-align: middle; border: 1px solid #bbb; }
.chip.miss { background: repeating-linear-gradient(45deg, #888 0 1.5px, #fff 1.5px 4px); }
.chip.absent { background: #f1f1f1; }
"""
HATCH = (
    '<pattern id="{id}" width="4" height="4" patternUnits="userSpaceOnUse" patternTransform="rotate(45)">'
    '<rect width="4" height="4" fill="#fff"/><rect width="1.5" height="4" fill="#888"/></pattern>'
)


# --- the lanes, run-length encoded ----------------------------------------------------------------
@dataclass(frozen=True)
class IdentitySegments:
    """One run's identity lanes, run-length encoded: each stretch of consecutive frames in which a
    ground-truth object is present and covered by one track (MISSED: by none), sorted by object and
    frame. The frames of the stretches of an object are exactly its present frames."""

    gt_ids: np.ndarray
    first: np.ndarray
    """The stretch's first frame."""
    last: np.ndarray
    """Its last frame (inclusive)."""
    track_ids: np.ndarray

    def lane(self, gt_id: int) -> IdentitySegments:
        """The object's stretches."""
        start, stop = np.searchsorted(self.gt_ids, [gt_id, gt_id + 1])
        part = slice(int(start), int(stop))
        return IdentitySegments(self.gt_ids[part], self.first[part], self.last[part], self.track_ids[part])


def identity_segments(present: np.ndarray, matches: np.ndarray) -> IdentitySegments:
    """The lanes of a run from CLEAR's (frame, gt id) of every evaluated ground-truth box and the run's
    (frame, gt id, track id) of every match (each a present box)."""
    present = np.asarray(present, np.int64).reshape(-1, 2)
    matches = np.asarray(matches, np.int64).reshape(-1, 3)
    order = np.lexsort((present[:, 0], present[:, 1]))
    frames, gt_ids = present[order, 0], present[order, 1]
    if frames.size == 0:
        empty = np.empty(0, np.int64)
        return IdentitySegments(empty, empty, empty, empty)
    # Each (gt id, frame) as one integer key, to find every present box's match with one search.
    stride = int(max(frames.max(), matches[:, 0].max(initial=0))) + 1
    keys = gt_ids * stride + frames
    match_keys = matches[:, 1] * stride + matches[:, 0]
    by_key = np.argsort(match_keys)
    sorted_keys = match_keys[by_key]
    tracks = np.full(keys.size, MISSED, np.int64)
    if sorted_keys.size:
        at = np.minimum(np.searchsorted(sorted_keys, keys), sorted_keys.size - 1)
        found = sorted_keys[at] == keys
        tracks[found] = matches[by_key[at[found]], 2]
    # A stretch ends where the object, the track or the run of consecutive frames changes.
    changed = (gt_ids[1:] != gt_ids[:-1]) | (frames[1:] != frames[:-1] + 1) | (tracks[1:] != tracks[:-1])
    starts = np.flatnonzero(np.concatenate([[True], changed]))
    ends = np.concatenate([starts[1:], [frames.size]]) - 1
    return IdentitySegments(gt_ids[starts], frames[starts], frames[ends], tracks[starts])


# --- the markers ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Marker:
    """An ID switch or a fragmentation of a run, as the timelines mark it."""

    kind: Literal["switch", "fragment"]
    run_index: int
    frame: int
    gt_id: int
    cause: str
    colour: str
    row_id: str
    """The id of its row in the switch or fragmentation table."""
    title: str


def markers(diff: DiffReport) -> list[Marker]:
    """Every run's ID switches, then its fragmentations (none when unknown)."""
    found = []
    for i, run in enumerate(diff.runs.values()):
        for e in run.events:
            cause = switch_cause(e)
            kept = [CUE_LABELS[cue] for cue, v in e.counterfactual.items() if v == "kept"]
            would = f"; {', '.join(kept)} would have kept it" if kept else ""
            title = (
                f"{run.name}, frame {e.frame}: GT {e.gt_id} went from track {e.prev_track_id} to track "
                f"{e.new_track_id} ({CAUSES.get(cause, cause)}){would}"
            )
            found.append(
                Marker("switch", i, e.frame, e.gt_id, cause, CAUSE_COLOURS[cause], switch_row_id(i, e), title)
            )
        for f in run.fragments or ():
            title = (
                f"{run.name}, frame {f.event.frame}: GT {f.event.gt_id} tracked again, by track "
                f"{f.event.tracker_id}, after {f.gap} untracked frames ({REASONS[f.cause]})"
            )
            found.append(
                Marker(
                    "fragment",
                    i,
                    f.event.frame,
                    f.event.gt_id,
                    f.cause,
                    REASON_COLOURS[f.cause],
                    fragment_row_id(i, f),
                    title,
                )
            )
    return found


# --- drawing --------------------------------------------------------------------------------------
def _hex(colours: np.ndarray) -> list[str]:
    return [f"#{r:02x}{g:02x}{b:02x}" for r, g, b in colours.tolist()]


def _tick_step(frames: int, most: int = 12) -> int:
    """A round step (1, 2 or 5 times a power of ten) giving at most `most` ticks over `frames`."""
    power = 10 ** max(0, math.floor(math.log10(max(frames / most, 1))))
    return next(s * power for s in (1, 2, 5, 10) if frames / (s * power) <= most)


@dataclass(frozen=True)
class _Layout:
    """Where frames and lanes go in a timeline's SVG."""

    first_frame: int
    last_frame: int
    runs: int
    label_width: float

    def x(self, frame: int) -> float:
        """The left edge of the frame's column."""
        return self.label_width + (frame - self.first_frame) * PLOT_WIDTH / (
            self.last_frame - self.first_frame + 1
        )

    def lane_top(self, group: int, run: int) -> float:
        pitch = MARK_BAND + LANE_HEIGHT + LANE_GAP
        return AXIS_HEIGHT + group * (self.runs * pitch + GROUP_GAP) + run * pitch + MARK_BAND

    @property
    def width(self) -> float:
        return self.label_width + PLOT_WIDTH + 8

    def height(self, groups: int) -> float:
        return self.lane_top(groups, 0) - MARK_BAND


def _axis(layout: _Layout, height: float) -> str:
    """Frame numbers at round steps along the top, and faint grid lines down through the lanes."""
    step = _tick_step(layout.last_frame - layout.first_frame + 1)
    ticks = sorted({layout.first_frame, *range(step, layout.last_frame + 1, step)})
    centre = PLOT_WIDTH / (layout.last_frame - layout.first_frame + 1) / 2
    grid = "".join(f"M{layout.x(f) + centre:.1f} {AXIS_HEIGHT - 4}V{height:.0f}" for f in ticks)
    labels = "".join(f'<text class="tick" x="{layout.x(f) + centre:.1f}" y="11">{f}</text>' for f in ticks)
    return f'<path class="grid" d="{grid}"/>{labels}'


def _lane(lane: IdentitySegments, layout: _Layout, top: float, run: str, run_index: int, hatch: str) -> str:
    """One object's lane of one run: its background (the absent frames), then a rectangle per stretch."""
    gt_id = int(lane.gt_ids[0]) if lane.gt_ids.size else -1
    parts = [
        f'<g class="lane" data-gt="{gt_id}" data-run-index="{run_index}">'
        f'<rect class="lane-bg" x="{layout.label_width}" y="{top}" width="{PLOT_WIDTH}" '
        f'height="{LANE_HEIGHT}"/>'
    ]
    colours = _hex(track_colors(np.maximum(lane.track_ids, 0)))
    for first, last, track, colour in zip(
        lane.first.tolist(), lane.last.tolist(), lane.track_ids.tolist(), colours, strict=True
    ):
        x, width = layout.x(first), layout.x(last + 1) - layout.x(first)
        missed = track == MISSED
        what = "missed (present, no track matched)" if missed else f"track {track}"
        frames = f"frame {first}" if first == last else f"frames {first}–{last}"
        fill = f"url(#{hatch})" if missed else colour
        parts.append(
            f'<rect x="{x:.1f}" y="{top}" width="{width:.1f}" height="{LANE_HEIGHT}" fill="{fill}" '
            f'data-first="{first}" data-last="{last}" data-track="{track}">'
            f"<title>GT {gt_id}, {escape(run)}: {what}, {frames}</title></rect>"
        )
        if not missed and width >= CHAR_WIDTH * len(str(track)) + 4:
            parts.append(
                f'<text class="id" x="{x + width / 2:.1f}" y="{top + LANE_HEIGHT - 2.5}">{track}</text>'
            )
    parts.append("</g>")
    return "".join(parts)


def _marker(marker: Marker, layout: _Layout, top: float) -> str:
    x = layout.x(marker.frame)
    if marker.kind == "switch":
        shape = (
            f'<path d="M{x - 4:.1f} {top - MARK_BAND}h8l-4 {MARK_BAND}z" fill="{marker.colour}"/>'
            f'<path class="cut" d="M{x:.1f} {top}v{LANE_HEIGHT}" stroke="{marker.colour}"/>'
        )
    else:
        shape = f'<circle cx="{x:.1f}" cy="{top + LANE_HEIGHT / 2}" r="3.5" fill="{marker.colour}"/>'
    return (
        f'<a class="marker {marker.kind}" href="#{marker.row_id}" data-cause="{marker.cause}" '
        f'data-run-index="{marker.run_index}" data-frame="{marker.frame}" data-gt="{marker.gt_id}">'
        f"<title>{escape(marker.title)}</title>{shape}</a>"
    )


def _timeline_svg(
    gt_ids: Sequence[int],
    lanes: Sequence[IdentitySegments],
    shown: Sequence[Marker],
    runs: Sequence[str],
    layout: _Layout,
    svg_id: str,
) -> str:
    """The lanes of the objects, in the order given, with their markers on top."""
    hatch = f"{svg_id}-miss"
    height = layout.height(len(gt_ids))
    group = {g: k for k, g in enumerate(gt_ids)}
    parts = [
        f'<svg class="timeline" id="{svg_id}" width="{layout.width:.0f}" '
        f'height="{height:.0f}" viewBox="0 0 {layout.width:.0f} {height:.0f}">'
        f"<defs>{HATCH.format(id=hatch)}</defs>{_axis(layout, height)}"
    ]
    for k, gt_id in enumerate(gt_ids):
        parts.append(
            f'<text class="gt" x="2" y="{layout.lane_top(k, 0) + LANE_HEIGHT - 2}">GT {gt_id}</text>'
        )
        for i, run in enumerate(runs):
            top = layout.lane_top(k, i)
            parts.append(
                f'<text class="run" x="{layout.label_width - 4:.1f}" y="{top + LANE_HEIGHT - 2}" '
                f'text-anchor="end">{escape(run)}</text>'
            )
            parts.append(_lane(lanes[i].lane(gt_id), layout, top, run, i, hatch))
    parts += [
        _marker(m, layout, layout.lane_top(group[m.gt_id], m.run_index)) for m in shown if m.gt_id in group
    ]
    parts.append("</svg>")
    return "".join(parts)


def _legend(shown: Sequence[Marker]) -> str:
    """What the colours, hatching and markers mean; each cause chooses the rows of that cause."""
    samples = "".join(
        f'<span class="chip" style="background:{c}"></span>' for c in _hex(track_colors(np.arange(1, 4)))
    )
    keys = [
        f"<span>{samples} covered by a track (its viewer colour, its id written on it)</span>",
        '<span><span class="chip miss"></span> missed: in the ground truth, no track matched</span>',
        '<span><span class="chip absent"></span> absent: not in the ground truth</span>',
    ]
    # Switch causes, then fragmentation causes, each in its table's order.
    rank = [*(("switch", c) for c in CAUSE_COLOURS), *(("fragment", r) for r in REASONS)]
    causes = sorted({(m.kind, m.cause, m.colour) for m in shown}, key=lambda key: rank.index(key[:2]))
    for kind, cause, colour in causes:
        glyph, name = ("▼", CAUSES.get(cause, cause)) if kind == "switch" else ("●", REASONS[cause])
        what = "ID switch" if kind == "switch" else "fragmentation"
        label = filter_label(RowFilter(cause), f"{what}: {escape(name)}", f"only the rows of {name}")
        keys.append(f'<span><span style="color:{colour}">{glyph}</span> {label}</span>')
    return f'<div class="legend">{" ".join(keys)}</div>'


def timelines_unavailable(diff: DiffReport) -> str | None:
    """Why the report has no identity timelines, or None when it has."""
    if not diff.has_gt:
        return "No identity timelines: without ground truth there is no object to follow."
    if diff.present is None or any(run.matches is None for run in diff.runs.values()):
        return (
            "No identity timelines: the runs' matches are unknown (a diff of two recordings has their "
            "recorded ID switches, not which track covered each object at each frame); `grasp-viewer diff "
            "SEQ` on the sequence draws them."
        )
    return None


def identity_timelines(diff: DiffReport) -> str:
    """The timelines section's body: the legend, the objects with switches or fragmentations, the rest
    under a <details>; or why there are none."""
    why = timelines_unavailable(diff)
    if why is not None:
        return f'<p class="note" id="no-timelines">{escape(why)}</p>'
    assert diff.present is not None
    runs = list(diff.runs)
    lanes = [identity_segments(diff.present, run.matches) for run in diff.runs.values()]
    shown = markers(diff)
    objects = np.unique(np.asarray(diff.present, np.int64).reshape(-1, 2)[:, 1]).tolist()
    counts = Counter(m.gt_id for m in shown)
    # The object with the most switches and fragmentations first.
    eventful = sorted((g for g in objects if g in counts), key=lambda g: (-counts[g], g))
    quiet = [g for g in objects if g not in counts]
    last_frame = max(diff.frames_compared, int(np.asarray(diff.present)[:, 0].max(initial=1)))
    layout = _Layout(1, last_frame, len(runs), 48 + CHAR_WIDTH * max(len(r) for r in runs) + 8)
    intro = (
        "<p>A lane per run for each ground-truth object, x the frame: the track that covered the object "
        "at each frame (CLEAR's matches). A marker's tooltip says what happened; its link leads to its "
        "row.</p>"
    )
    parts = [intro, _legend(shown)]
    if eventful:
        parts.append(_timeline_svg(eventful, lanes, shown, runs, layout, "timelines-eventful"))
    if quiet:
        svg = _timeline_svg(quiet, lanes, shown, runs, layout, "timelines-quiet")
        summary = f"{len(quiet)} objects without a switch or a fragmentation in any run"
        parts.append(f"<details{'' if eventful else ' open'}><summary>{summary}</summary>{svg}</details>")
    if not objects:
        parts.append("<p>No ground-truth object in the frames compared.</p>")
    return "".join(parts)


# --- switches per 50 frames -----------------------------------------------------------------------
def switch_bins(frames: np.ndarray, last_frame: int) -> np.ndarray:
    """Switches per bin of BIN_FRAMES frames (1-50, 51-100, ...) up to last_frame."""
    bins = max(1, math.ceil(last_frame / BIN_FRAMES))
    return np.bincount((np.asarray(frames, np.int64) - 1) // BIN_FRAMES, minlength=bins)


def switch_bars(diff: DiffReport) -> str:
    """A bar group per BIN_FRAMES frames, a bar per run, with a legend of the runs."""
    runs = list(diff.runs.values())
    last_frame = max([diff.frames_compared, *(e.frame for run in runs for e in run.events)])
    counts = np.stack(
        [switch_bins(np.array([e.frame for e in run.events], np.int64), last_frame) for run in runs]
    )
    # Pixels: a bar's pitch, the axis labels' margin, the margin above the plot, the plot's height.
    bar, left, top, plot = 14, 34, 8, 100
    group = max(46, len(runs) * bar + 12)
    most = max(1, int(counts.max()))
    width, height = left + counts.shape[1] * group + 4, top + plot + 30

    def y(count: int) -> float:
        return top + plot * (1 - count / most)

    parts = [
        f'<svg class="bars" id="switch-bars" width="{width}" '
        f'height="{height}" viewBox="0 0 {width} {height}">'
    ]
    levels = range(0, most + 1, _tick_step(most, most=5))
    parts.append(f'<path class="grid" d="{"".join(f"M{left} {y(v):.1f}H{width - 4}" for v in levels)}"/>')
    parts += [f'<text class="tick" x="{left - 12}" y="{y(v) + 3:.1f}">{v}</text>' for v in levels]
    for b in range(counts.shape[1]):
        first, last = b * BIN_FRAMES + 1, min((b + 1) * BIN_FRAMES, last_frame)
        x0 = left + b * group + (group - len(runs) * bar) / 2
        for i, run in enumerate(runs):
            count = int(counts[i, b])
            title = (
                f"{escape(run.name)}, frames {first}–{last}: {count} ID switch{'' if count == 1 else 'es'}"
            )
            parts.append(
                f'<rect x="{x0 + i * bar:.1f}" y="{y(count):.1f}" width="{bar - 2}" '
                f'height="{top + plot - y(count):.1f}" fill="{RUN_COLOURS[i]}" data-run-index="{i}" '
                f'data-bin="{b}" data-count="{count}"><title>{title}</title></rect>'
            )
        centre = left + b * group + group / 2
        parts.append(f'<text class="tick" x="{centre:.1f}" y="{top + plot + 14}">{first}–{last}</text>')
    parts.append("</svg>")
    keys = " ".join(
        f'<span><span class="chip" style="background:{RUN_COLOURS[i]}"></span> {escape(run.name)} '
        f"({int(counts[i].sum())})</span>"
        for i, run in enumerate(runs)
    )
    return "".join(parts) + f'<div class="legend">{keys}</div>'
