"""The HTML failure report of a diff, for people who would rather look than read.

One self-contained file (images embedded as JPEG data URIs, pictures as inline SVG, no scripts, no
external resources): a summary (ID switches per run, those only one run makes, where the runs
diverge, what each geometric cue would have done with each run's switches, the config), the pictures
(timelines.py: an identity timeline per ground-truth object, the switches per 50 frames), the causes
per run, whose counts choose the rows and markers shown (rows.py: CSS only), every ID switch in a
table with a counterfactual verdict per cue (counterfactuals.py), every fragmentation, then one card
per switch that only one run makes: image crops of the frame before (where the GT object was last
matched to its previous track) and the switch frame, with the masks and the detection boxes of each
run drawn and labelled with that run's track ids, the depth crop (colour-mapped), the cue values of
the deciding pairs and the cost-matrix rows that decided it, with the chosen pair highlighted. Images
come from a FrameSource (the recordings); without one the report says why there are none. Written
atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from grasp_viewer.recording.frame_view import FrameSource
from grasp_viewer.report.counterfactuals import (
    VERDICT_STYLE,
    counterfactual_summary,
    own_cue,
    verdict_attributes,
    verdict_cells,
    verdict_headers,
    verdict_legend,
)
from grasp_viewer.report.crops import crop_region, data_uri, render_crop, render_depth
from grasp_viewer.report.html import STYLE, escape, number, table
from grasp_viewer.report.rows import (
    RowFilter,
    filter_bar,
    filter_count_table,
    filter_inputs,
    filter_style,
    fragment_row_id,
    row_filters,
    switch_cause,
    switch_row_id,
)
from grasp_viewer.report.timelines import TIMELINE_STYLE, identity_timelines, switch_bars
from grasp_viewer.support.output_files import write_text
from grasp_viewer.triage.fragment_causes import fragment_counts
from grasp_viewer.triage.model import CAUSES, REASONS, CueRow, DiffReport, SwitchEvent
from grasp_viewer.triage.switch_causes import cause_counts
from grasp_viewer.viewer.links import report_link, view_command_line
from tracker.trace import CUE_LABELS

MAX_DIVERGENCE_ROWS = 200


def _anchor(event: SwitchEvent) -> str:
    return f"switch-{event.run}-{event.frame}-{event.gt_id}"


def _summary(diff: DiffReport) -> str:
    names = list(diff.runs)
    rows = []
    for name, run in diff.runs.items():
        idsw = "no GT" if run.idsw is None else str(run.idsw)
        rows.append(
            [
                f'<td class="name">{escape(name)}</td>',
                f'<td data-idsw-run="{escape(name)}">{idsw}</td>',
                f'<td data-only-run="{escape(name)}">{len(diff.only_in[name])}</td>',
                str(run.frames),
            ]
        )
    parts = [
        f"<p>Sequence <b>{escape(diff.sequence)}</b>, {diff.frames_compared} frames compared. "
        f"The runs differ in: {escape(', '.join(diff.config_differences()) or 'nothing')}.</p>",
        table(['<th class="name">run</th>', "ID switches", "only in this run", "frames"], rows),
    ]
    if diff.divergence_frames:
        parts.append(
            f"<p>The runs' assignments diverge on {len(diff.divergence_frames)} frames, first at frame "
            f"{diff.first_divergence} ({len(diff.divergences)} streaks; divergence of a switch traced by "
            f"{escape(diff.divergence_basis)}).</p>"
        )
    else:
        parts.append("<p>The runs' assignments never diverge.</p>")
    if not diff.has_gt:
        parts.append('<p class="note">No ground truth: no ID switches, only where the runs diverge.</p>')
    else:
        parts.append(counterfactual_summary(diff))
    first = diff.runs[names[0]].config
    differing = diff.config_differences()
    items = []
    for key in sorted(first):
        shown = differing[key].values() if key in differing else [first[key]]
        value = " / ".join(escape(v) for v in shown)
        items.append(f"<div>{escape(key)} = {'<b>' + value + '</b>' if key in differing else value}</div>")
    parts.append(f"<h3>Config ({escape(' / '.join(names))} where they differ)</h3>")
    parts.append(f'<div class="config">{"".join(items)}</div>')
    return "".join(parts)


def _viewer_cell(event: SwitchEvent, recordings: Mapping[str, Path], folder: Path) -> str:
    """A link that opens the event's recording at its frame when the report is served (the recording in
    the report's folder), and the command that does it from a shell."""
    recording = recordings.get(event.run)
    if recording is None:
        return "–"
    # Opened where the switch was decided: the frame CLEAR counts it at can be min_hits frames later.
    command = escape(view_command_line(recording, event.decision_frame))
    if recording.parent.resolve() != folder.resolve():
        return f"<code>{command}</code>"
    href = escape(report_link(recording, event.decision_frame))
    return f'<a class="viewer" href="{href}" title="{command}">frame {event.decision_frame}</a>'


def _events_table(diff: DiffReport, recordings: Mapping[str, Path], folder: Path) -> str:
    header = ["run", "frame", "decided at", "GT id", "previous track", "new track", "stage"]
    header += ["divergence from", "only here", "cause", *verdict_headers(), "viewer"]
    rows = []
    for i, run in enumerate(diff.runs.values()):
        own = own_cue(run)
        for e in run.events:
            cause = switch_cause(e)
            cells = [
                f"<td>{c}</td>"
                for c in (
                    escape(e.run),
                    str(e.frame),
                    str(e.decision_frame),
                    str(e.gt_id),
                    str(e.prev_track_id),
                    str(e.new_track_id),
                    escape(e.stage or "?"),
                    "–" if e.divergence_frame is None else str(e.divergence_frame),
                    f'<a href="#{_anchor(e)}">yes</a>' if e.only_in_run else "",
                    escape(CAUSES.get(cause, cause)),
                )
            ]
            cells += [*verdict_cells(e, own), f"<td>{_viewer_cell(e, recordings, folder)}</td>"]
            attributes = (
                f'id="{switch_row_id(i, e)}" class="event{" only" if e.only_in_run else ""}" '
                f'data-run="{escape(e.run)}" data-run-index="{i}" data-cause="{cause}" '
                f'data-frame="{e.frame}" data-decided="{e.decision_frame}" data-gt="{e.gt_id}" '
                f'data-prev="{e.prev_track_id}" '
                f'data-new="{e.new_track_id}" data-only="{int(e.only_in_run)}"{verdict_attributes(e)}'
            )
            rows.append(f"<tr {attributes}>{''.join(cells)}</tr>")
    head = "".join(f"<th>{h}</th>" if not h.startswith("<") else h for h in header)
    if not rows:
        return "<p>No ID switches in either run.</p>"
    return f'<table id="switches"><tr>{head}</tr>{"".join(rows)}</table>{verdict_legend()}'


def _fragment_rows(diff: DiffReport) -> str:
    """Every fragmentation of every run, a row each (what the timelines' dots link to)."""
    header = ["run", "frame", "GT id", "track", "track before the gap", "last tracked", "gap", "cause"]
    header.append("gap frames by reason")
    rows = []
    for i, run in enumerate(diff.runs.values()):
        for f in run.fragments or ():
            event = f.event
            reasons = ", ".join(f"{REASONS[r]} {n}" for r, n in f.reasons.items() if n)
            cells = [escape(run.name), event.frame, event.gt_id, event.tracker_id, event.prev_tracker_id]
            cells += [event.prev_match_frame, f.gap, escape(REASONS[f.cause]), escape(reasons)]
            attributes = (
                f'id="{fragment_row_id(i, f)}" class="fragment" data-run="{escape(run.name)}" '
                f'data-run-index="{i}" data-cause="{f.cause}" data-frame="{event.frame}" '
                f'data-gt="{event.gt_id}"'
            )
            rows.append(f"<tr {attributes}>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    if not rows:
        return ""
    head = "".join(f"<th>{h}</th>" for h in header)
    return (
        f"<details><summary>{len(rows)} fragmentations, a row each</summary>"
        f'<table id="fragmentations"><tr>{head}</tr>{"".join(rows)}</table></details>'
    )


def _causes_by_run(diff: DiffReport) -> list[dict[str, int]]:
    """Each run's ID switches and fragmentations by cause (the ids of the two never coincide)."""
    return [
        {**cause_counts(run.events), **fragment_counts(run.fragments or ())} for run in diff.runs.values()
    ]


def _causes_table(diff: DiffReport, offered: set[RowFilter]) -> str:
    """Cause x run: how many of each run's ID switches each cause explains, each count a filter."""
    columns = [(i, run.name, run.name, cause_counts(run.events)) for i, run in enumerate(diff.runs.values())]
    return filter_count_table({**CAUSES, "?": "?"}, columns, "cause-run", offered)


def _fragments_table(diff: DiffReport, offered: set[RowFilter]) -> str:
    """Cause x run: how many of each run's fragmentations each cause explains ("" when unknown)."""
    columns = [
        (i, run.name, f"{run.name} ({len(run.fragments)})", fragment_counts(run.fragments))
        for i, run in enumerate(diff.runs.values())
        if run.fragments is not None
    ]
    return filter_count_table(REASONS, columns, "fragment-run", offered) if columns else ""


def _divergence_table(diff: DiffReport) -> str:
    names = list(diff.runs)
    header = ["first frame", "last frame", "frames", *(f"{escape(n)} track" for n in names)]
    shown = diff.divergences[:MAX_DIVERGENCE_ROWS]
    rows = [
        [str(d.first_frame), str(d.last_frame), str(d.frames)] + [d.track_text(n) for n in names]
        for d in shown
    ]
    more = len(diff.divergences) - len(shown)
    tail = f"<p>… and {more} more (see the JSON).</p>" if more > 0 else ""
    return table(header, rows) + tail


def _pairs_table(event: SwitchEvent) -> str:
    other = f"track {event.other_track_id}" if event.other_track_id >= 0 else "no track"
    pairs = [
        (f"{event.run}: detection → new track {event.new_track_id}", event.chosen, "chosen", event.stage),
        (
            f"{event.run}: detection vs previous track {event.prev_track_id}",
            event.previous,
            "prev",
            "in no stage",
        ),
        (f"{event.other_run}: detection → {other}", event.other_chosen, "", event.other_stage or "–"),
    ]
    header = ['<th class="name">pair</th>', "stage", *(CUE_LABELS.values())]
    rows = []
    for title, pair, css, missing in pairs:
        if pair is None:
            rows.append([f'<td class="name">{escape(title)}</td>', escape(missing)] + ["–"] * len(CUE_LABELS))
            continue
        values = [number(pair.cues.get(cue)) for cue in CUE_LABELS]
        rows.append([f'<td class="name {css}">{escape(title)}</td>', escape(pair.stage), *values])
    return table(header, rows)


def _cue_row_table(row: CueRow, prev_track: int | None) -> str:
    def css(track_id: int) -> str:
        if track_id == row.matched_track:
            return "chosen"
        return "prev" if track_id == prev_track else ""

    header = ['<th class="name">cue</th>'] + [f'<th class="{css(t)}">track {t}</th>' for t in row.track_ids]
    body = [
        [f'<td class="name">{escape(CUE_LABELS.get(cue, cue))}</td>']
        + [f'<td class="{css(t)}">{number(v)}</td>' for t, v in zip(row.track_ids, values, strict=True)]
        for cue, values in row.cues.items()
    ]
    body.append(
        ['<td class="name">gate</td>']
        + [
            f'<td class="{css(t)}">{"✓" if g else "·"}</td>'
            for t, g in zip(row.track_ids, row.gate, strict=True)
        ]
    )
    matched = f"track {row.matched_track}" if row.matched_track >= 0 else "no track"
    title = f"{row.run}, stage {row.stage}: detection {row.det_row} → {matched}"
    return f"<h3>{escape(title)}</h3>" + table(header, body)


def _facts(event: SwitchEvent) -> str:
    rows: list[tuple[str, str]] = [("decided by", event.stage or "unknown")]
    if event.cause is not None:
        detail = f" ({event.cause.detail})" if event.cause.detail else ""
        rows.append(("cause", event.cause.label + detail))
    det = event.detection
    if det is not None:
        rows.append(
            (
                "detection",
                f"row {det.row}, score {det.score:.2f}, depth {number(det.depth)}, "
                f"DANC occlusion {number(det.occlusion)}",
            )
        )
    if event.occluder is not None:
        occ = event.occluder
        tracks = ", ".join(f"{run} track {t}" for run, t in occ.track_ids.items())
        rows.append(("occluded by", f"detection {occ.row}, depth {number(occ.depth)} ({tracks})"))
    for title, track in (("new track", event.new_track), ("previous track", event.prev_track)):
        if track is not None:
            rows.append(
                (
                    title,
                    f"{track.track_id}: predicted depth {number(track.depth)}, DANC noise scale "
                    f"{number(track.noise_scale)}, occlusion {number(track.occlusion)}",
                )
            )
    took = "nothing" if event.prev_track_took < 0 else f"detection {event.prev_track_took}"
    alive = "alive" if event.prev_track_alive else "not alive"
    rows.append(("previous track at the switch", f"{event.prev_track_id} ({alive}) took {took}"))
    other = "no track" if event.other_track_id < 0 else f"track {event.other_track_id}"
    rows.append((f"{event.other_run} run", f"gave the detection to {other} ({event.other_stage or '–'})"))
    others = ", ".join(f"frame {f} ({a} → {b})" for f, a, b in event.other_switches) or "none"
    rows.append((f"{event.other_run}'s switches of GT {event.gt_id}", others))
    rows.append(("last matched before", str(event.prev_match_frame) if event.prev_match_frame > 0 else "–"))
    divergence = "never (the runs agree up to the switch)"
    if event.divergence_frame is not None:
        divergence = str(event.divergence_frame)
    rows.append(("assignments diverged from frame", divergence))
    return table(["what", "value"], ([escape(a), escape(b)] for a, b in rows), classes="facts")


def _before_frame(event: SwitchEvent) -> int:
    """The frame a card shows as `before`: where the GT object was last matched, else the one before."""
    return event.prev_match_frame if event.prev_match_frame > 0 else event.frame - 1


def _figures(
    event: SwitchEvent, runs: Sequence[str], frames: FrameSource | None, no_images: str | None
) -> str:
    """Before/after crops per run and the depth crop at the switch, or why there are none."""
    missing = f'<p class="note">{escape(no_images or "no images recorded at this frame")}</p>'
    if frames is None:
        return missing
    before_frame = _before_frame(event)
    # Earlier frame first: the recordings are read forwards (see render_report).
    before = {run: frames.view(run, before_frame) if before_frame >= 1 else None for run in runs}
    after = {run: frames.view(run, event.decision_frame) for run in runs}
    shown = after[event.run]
    if shown is None or shown.rgb is None:
        return missing
    before_own = before[event.run]
    before_row = -1
    if before_own is not None:
        hits = np.flatnonzero(before_own.track_ids == event.prev_track_id)
        before_row = int(hits[0]) if hits.size else -1
    involved = {event.prev_track_id, event.new_track_id, event.other_track_id}
    boxes = []
    for view in [*after.values(), *before.values()]:
        if view is not None:
            boxes += [box for box, t in zip(view.boxes, view.track_ids, strict=True) if t in involved]
    if event.detection is not None:
        boxes.append(np.array(event.detection.box))
    region = crop_region(boxes, shown.rgb.shape[:2])
    if region is None:
        return '<p class="note">no boxes to crop around</p>'
    rows = []
    for run in runs:
        figures = []
        for label, frame, view, row in (
            ("before", before_frame, before[run], before_row),
            ("decided", event.decision_frame, after[run], event.det_row),
        ):
            if view is not None and view.rgb is not None:
                caption = f"{run}, frame {frame} ({label}): boxes labelled with {run}'s track ids"
                figures.append(_figure(render_crop(view, region, row), caption))
        if run == event.run and shown.depth is not None:
            image, low, high = render_depth(shown.depth, region)
            unit = shown.depth_unit
            caption = f"depth at frame {event.decision_frame}, {low:.2f} (blue) to {high:.2f} (red) {unit}"
            figures.append(_figure(image, caption))
        rows.append(f'<div class="figures">{"".join(figures)}</div>')
    return "".join(rows)


def _figure(image: np.ndarray, caption: str) -> str:
    text = escape(caption)
    return f'<figure><img src="{data_uri(image)}" alt="{text}"><figcaption>{text}</figcaption></figure>'


def _decided(event: SwitchEvent) -> str:
    """' (decided at frame D)' where the decision was before the frame CLEAR counts the switch at."""
    return "" if event.decision_frame == event.frame else f" (decided at frame {event.decision_frame})"


def _card(event: SwitchEvent, runs: Sequence[str], frames: FrameSource | None, no_images: str | None) -> str:
    title = (
        f"Only in {event.run}: frame {event.frame}{_decided(event)}, GT {event.gt_id}: "
        f"track {event.prev_track_id} → {event.new_track_id}"
    )
    rows = "".join(
        _cue_row_table(r, event.prev_track_id if r.run == event.run else None) for r in event.decision_rows
    )
    attributes = (
        f'id="{_anchor(event)}" data-run="{escape(event.run)}" data-frame="{event.frame}" '
        f'data-gt="{event.gt_id}" data-prev="{event.prev_track_id}" data-new="{event.new_track_id}"'
    )
    return (
        f'<section class="card" {attributes}><h2>{escape(title)}</h2>'
        f"{_facts(event)}{_figures(event, runs, frames, no_images)}"
        f"<h3>Cue values of the pairs involved</h3>{_pairs_table(event)}{rows}</section>"
    )


def render_report(
    diff: DiffReport,
    frames: FrameSource | None,
    no_images: str | None = None,
    recordings: Mapping[str, Path] | None = None,
    folder: Path = Path(),
) -> str:
    """The whole report as one HTML document. frames: where the images come from (None: nowhere);
    no_images: why there are none (no recording, a light recording, ...), said at the top and where
    images would be; recordings: run -> the recording each event row links to (grasp-viewer serve opens
    those in the report's `folder` at the event's frame)."""
    runs = list(diff.runs)
    title = f"ID switches: {' vs '.join(runs)} on {diff.sequence}"
    events = [e for name in runs for e in diff.only_in[name]]
    # Rendered in the order of the frames they show and listed in the report's: a recording's raw
    # images are read by a forward pass, and a frame behind the pass costs a new pass from the start.
    rendered = {
        i: _card(events[i], runs, frames, no_images)
        for i in sorted(
            range(len(events)), key=lambda i: (_before_frame(events[i]), events[i].decision_frame)
        )
    }
    cards = "".join(rendered[i] for i in range(len(events)))
    filters = row_filters(_causes_by_run(diff)) if diff.has_gt else []
    offered = set(filters)
    body = [filter_inputs(filters), f"<h1>{escape(title)}</h1>", _summary(diff)]
    if no_images:
        body.append(f'<p class="note">{escape(no_images)}</p>')
    if diff.has_gt:
        body += [
            '<section id="pictures"><h2 id="timelines">Identity timelines</h2>',
            identity_timelines(diff),
        ]
        body += ["<h3>ID switches per 50 frames</h3>", switch_bars(diff), "</section>"]
        body += ["<h2>Causes (README: Causes of ID switches)</h2>", filter_bar(runs)]
        body.append(_causes_table(diff, offered))
        fragments = _fragments_table(diff, offered)
        if fragments:
            body += ["<h3>Fragmentations and their causes (README: Causes of fragmentations)</h3>", fragments]
    body += ["<h2>ID switches</h2>", _events_table(diff, recordings or {}, folder)]
    if diff.has_gt:
        body.append(_fragment_rows(diff))
    if cards:
        body += ["<h2>Switches only one run makes</h2>", cards]
    elif diff.has_gt:
        body.append("<p>Both runs make the same ID switches.</p>")
    if diff.divergences:
        body += ["<h2>Where the assignments diverge</h2>", _divergence_table(diff)]
    style = "".join([STYLE, VERDICT_STYLE, TIMELINE_STYLE, filter_style(filters)])
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
        f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n"
    )


def write_report(
    path: Path,
    diff: DiffReport,
    frames: FrameSource | None,
    no_images: str | None = None,
    recordings: Mapping[str, Path] | None = None,
) -> None:
    """Render the report and write it atomically."""
    path = Path(path)
    write_text(path, render_report(diff, frames, no_images, recordings, path.parent))
