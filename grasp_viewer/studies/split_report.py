"""The index report of `grasp-viewer diff SPLIT_DIR`: the sequences ranked by the difference in ID
switches between the runs, the totals per run and per cause, and links into each sequence's report and
side-by-side recording (files beside the index, linked by relative URLs so the folder can move); the same
ranking printed as a table. An interrupted split's index lists what finished and names the rest; a
sequence that failed is listed with its reason.
"""

from __future__ import annotations

import urllib.parse
from pathlib import Path

from rich.console import Console
from rich.table import Table

from grasp_viewer.report.console import print_count_table
from grasp_viewer.report.html import STYLE, count_table, escape
from grasp_viewer.studies.split_diff import SequenceDiff, SplitDiff
from grasp_viewer.support.output_files import write_text
from grasp_viewer.triage.model import CAUSES, REASONS
from grasp_viewer.viewer.links import view_command_line


def _count(value: int | None) -> str:
    return "no GT" if value is None else str(value)


def _signed(value: int | None) -> str:
    return "–" if value is None else f"{value:+d}"


def _href(target: Path, folder: Path) -> str:
    """A relative link from the index's folder (the outputs share it; else an absolute file URL)."""
    if target.parent.resolve() == folder.resolve():
        return urllib.parse.quote(target.name)
    return target.resolve().as_uri()


SWITCH_CAUSES = {**CAUSES, "?": "?"}
"""ID-switch cause id -> its name, the unclassified ('?') last."""


def _sequence_row(rank: int, s: SequenceDiff, folder: Path, runs: tuple[str, ...]) -> str:
    report = f'<a class="report" href="{escape(_href(s.report, folder))}">{escape(s.name)}</a>'
    if s.recording is None:
        recording = "–"
    else:
        command = escape(view_command_line(s.recording, None))
        recording = (
            f'<a class="recording" href="{escape(_href(s.recording, folder))}">{escape(s.recording.name)}</a>'
            f"<br><code>{command}</code>"
        )
    cells = [
        str(rank),
        f'<td class="name">{report}</td>',
        str(s.frames),
        *(_count(s.idsw[name]) for name in runs),
        _signed(s.difference),
        *(str(s.only_in[name]) for name in runs),
        f'<td class="name">{recording}</td>',
    ]
    body = "".join(c if c.startswith("<td") else f"<td>{c}</td>" for c in cells)
    attributes = (
        f'class="sequence" data-sequence="{escape(s.name)}" data-difference="{_signed(s.difference)}"'
    )
    return f"<tr {attributes}>{body}</tr>"


def render_index(split: SplitDiff, folder: Path) -> str:
    """The index as one HTML document (no scripts, no external resources) for a file in `folder`."""
    first, second = split.runs[:2]
    title = f"ID switches: {first} vs {second} on {split.split}"
    header = ["#", '<th class="name">sequence (report)</th>', "frames"]
    header += [f"IDSW {escape(n)}" for n in split.runs]
    header += [f"difference ({escape(first)} − {escape(second)})"]
    header += [f"only in {escape(n)}" for n in split.runs]
    header += ['<th class="name">side-by-side recording</th>']
    head = "".join(h if h.startswith("<th") else f"<th>{h}</th>" for h in header)
    rows = [_sequence_row(k, s, folder, split.runs) for k, s in enumerate(split.ranked(), start=1)]
    totals = split.totals()
    difference = totals[first]["idsw"] - totals[second]["idsw"]
    total_cells = ["", '<td class="name">total</td>', str(sum(s.frames for s in split.finished))]
    total_cells += [f'<td data-total-idsw="{escape(n)}">{totals[n]["idsw"]}</td>' for n in split.runs]
    total_cells += [_signed(difference), *(str(totals[n]["only_in"]) for n in split.runs), ""]
    rows.append(
        '<tr class="total">'
        + "".join(c if c.startswith("<td") else f"<td>{c}</td>" for c in total_cells)
        + "</tr>"
    )
    body = [
        f"<h1>{escape(title)}</h1>",
        f"<p>{len(split.finished)} of {split.total} sequences compared, "
        f"ranked by the difference in ID switches (either sign, largest first); each name opens the "
        f"sequence's report. Serve a report to open its switches in the web viewer: "
        f"<code>grasp-viewer report REPORT.html --serve</code>.</p>",
    ]
    if split.unfinished:
        missing = escape(", ".join(split.unfinished))
        body.append(f'<p class="note" id="unfinished">Interrupted: not compared: {missing}.</p>')
    if split.failed:
        items = "".join(
            f'<li data-sequence="{escape(f.name)}"><b>{escape(f.name)}</b>: {escape(f.reason)}</li>'
            for f in split.failed
        )
        body.append(f'<p class="note">Failed, not compared:</p><ul id="failed">{items}</ul>')
    body.append(f'<table id="sequences"><tr>{head}</tr>{"".join(rows)}</table>')
    sections = (
        ("causes", "ID switches", "cause-run", SWITCH_CAUSES, totals),
        ("fragmentations", "fragmentations", "fragment-run", REASONS, split.fragment_totals()),
    )
    for table_id, what, attribute, labels, counts in sections:
        columns = {name: (name, counts[name]) for name in split.runs}
        shown = count_table(labels, columns, attribute, table_id=table_id)
        if shown:
            body += [f"<h2>Causes of the {what}, over the split (README: Causes of {what})</h2>", shown]
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
        f"<style>{STYLE}</style></head><body>{''.join(body)}</body></html>\n"
    )


def write_index(path: Path, split: SplitDiff) -> None:
    """Render the index and write it atomically."""
    write_text(path, render_index(split, path.parent))


def print_index(split: SplitDiff, console: Console) -> None:
    """The ranking and the cause totals as terminal tables."""
    first, second = split.runs[:2]
    table = Table(title=f"ID switches on {split.split}: {first} vs {second}", title_justify="left")
    for column in ("sequence", "frames", *(f"IDSW {n}" for n in split.runs), f"{first} − {second}"):
        table.add_column(column, justify="left" if column == "sequence" else "right")
    for s in split.ranked():
        idsw = (_count(s.idsw[n]) for n in split.runs)
        table.add_row(s.name, str(s.frames), *idsw, _signed(s.difference))
    totals = split.totals()
    table.add_row(
        "total",
        str(sum(s.frames for s in split.finished)),
        *(str(totals[n]["idsw"]) for n in split.runs),
        _signed(totals[first]["idsw"] - totals[second]["idsw"]),
        style="bold",
    )
    console.print(table)
    print_count_table(console, "causes over the split", SWITCH_CAUSES, {n: totals[n] for n in split.runs})
    fragments = split.fragment_totals()
    print_count_table(
        console, "causes of the fragmentations over the split", REASONS, {n: fragments[n] for n in split.runs}
    )
    if split.unfinished:
        console.print(f"  not compared (interrupted): {', '.join(split.unfinished)}", markup=False)
    for failure in split.failed:
        console.print(f"  failed: {failure.name}: {failure.reason}", markup=False, highlight=False)
