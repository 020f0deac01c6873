"""The report's pictures and filters say what the diff says: identity timelines that are CLEAR's matches,
a marker per switch and fragmentation, bars that add up to the switches, the counterfactual verdicts
per switch and per run, a row per fragmentation; the page stays self-contained, and its CSS-only
filter works in Chromium."""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.recording.scene_geometry import track_colors
from grasp_viewer.report.counterfactuals import VERDICT_MEANINGS, own_cue
from grasp_viewer.report.diff_report import render_report, write_report
from grasp_viewer.report.rows import RowFilter, switch_cause
from grasp_viewer.report.timelines import BIN_FRAMES, MISSED, identity_segments
from grasp_viewer.triage.model import CAUSES, REASONS, DiffReport
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM, run_in_page
from tests.helpers.dance_diff import dance_diff
from tests.helpers.report_html import ReportParser, parse
from tests.helpers.report_pictures import pictures_png
from tests.helpers.turnback import scene_comparison
from tracker.counterfactual import VERDICTS
from tracker.trace import GEOMETRIC_CUES


@pytest.fixture(scope="module")
def diff(tmp_path_factory: pytest.TempPathFactory) -> DiffReport:
    return dance_diff(tmp_path_factory.mktemp("dance"))


@pytest.fixture(scope="module")
def page(diff: DiffReport, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("report") / "dance__diff.html"
    write_report(path, diff, None, "no images: --record off")
    return path


@pytest.fixture(scope="module")
def parsed(page: Path) -> ReportParser:
    return parse(page.read_text())


def test_the_scene_has_what_the_pictures_show(diff: DiffReport) -> None:
    """Three runs, each with switches of more than one cause, fragmentations and matches: if the tracker
    changes so that the scene no longer has them, the tests below prove less."""
    assert len(diff.runs) == 3 and diff.present is not None
    for run in diff.runs.values():
        assert run.matches is not None and run.fragments
        assert len({switch_cause(e) for e in run.events}) > 1
    verdicts = {v for run in diff.runs.values() for e in run.events for v in e.counterfactual.values()}
    assert {"kept", "same"} <= verdicts


def test_the_lanes_are_run_length_encoded_present_frames() -> None:
    # GT 1: frames 1-10, track 5 then a miss, track 5 again, track 7; GT 2: frames 3-4 and 8-9 (absent
    # between), all track 2.
    present = np.array([[f, 1] for f in range(1, 11)] + [[3, 2], [4, 2], [8, 2], [9, 2]])
    matches = np.array(
        [[f, 1, 5] for f in (1, 2, 3, 6, 7, 8)] + [[9, 1, 7], [10, 1, 7]] + [[f, 2, 2] for f in (3, 4, 8, 9)]
    )
    lanes = identity_segments(present[::-1], matches[::-1])  # in any order
    stretches = list(zip(lanes.gt_ids, lanes.first, lanes.last, lanes.track_ids, strict=True))
    assert [tuple(map(int, s)) for s in stretches] == [
        (1, 1, 3, 5),
        (1, 4, 5, MISSED),
        (1, 6, 8, 5),
        (1, 9, 10, 7),
        (2, 3, 4, 2),
        (2, 8, 9, 2),
    ]
    assert identity_segments(present, np.empty((0, 3))).track_ids.tolist() == [MISSED, MISSED, MISSED]
    assert identity_segments(np.empty((0, 2)), matches).gt_ids.size == 0


def test_every_lane_is_clears_matches(diff: DiffReport, parsed: ReportParser) -> None:
    """For each object and run, the coloured frames and their tracks are exactly CLEAR's matches, the
    hatched ones the rest of the object's present frames; every object has its lanes on the page."""
    assert diff.present is not None
    objects = sorted(set(diff.present[:, 1].tolist()))
    assert sorted({gt for gt, _ in parsed.lanes}) == objects
    for i, run in enumerate(diff.runs.values()):
        assert run.matches is not None
        for gt in objects:
            stretches = parsed.lanes[(gt, i)]
            covered = {f: t for first, last, t in stretches if t != MISSED for f in range(first, last + 1)}
            missed = [f for first, last, t in stretches if t == MISSED for f in range(first, last + 1)]
            mine = run.matches[run.matches[:, 1] == gt]
            assert covered == dict(zip(mine[:, 0].tolist(), mine[:, 2].tolist(), strict=True))
            present = diff.present[diff.present[:, 1] == gt, 0].tolist()
            assert sorted([*covered, *missed]) == sorted(present)


def test_a_marker_per_switch_and_fragmentation_linking_to_its_row(
    diff: DiffReport, parsed: ReportParser
) -> None:
    want = []
    for i, run in enumerate(diff.runs.values()):
        want += [("switch", i, e.frame, e.gt_id, switch_cause(e)) for e in run.events]
        want += [("fragment", i, f.event.frame, f.event.gt_id, f.cause) for f in run.fragments or ()]
    got = [
        (
            m["class"].split()[1],
            int(m["data-run-index"]),
            int(m["data-frame"]),
            int(m["data-gt"]),
            m["data-cause"],
        )
        for m in parsed.markers
    ]
    assert sorted(got) == sorted(want)
    assert len(parsed.markers) == sum(len(r.events) + len(r.fragments or ()) for r in diff.runs.values())
    rows = {r["id"]: r for r in [*parsed.events, *parsed.fragments]}
    for marker in parsed.markers:
        row = rows[marker["href"].removeprefix("#")]
        assert (row["data-run-index"], row["data-frame"], row["data-gt"], row["data-cause"]) == (
            marker["data-run-index"],
            marker["data-frame"],
            marker["data-gt"],
            marker["data-cause"],
        )


def test_the_bars_add_up_to_each_runs_switches(diff: DiffReport, parsed: ReportParser) -> None:
    for i, run in enumerate(diff.runs.values()):
        bars = sorted(
            (int(b["data-bin"]), int(b["data-count"])) for b in parsed.bars if b["data-run-index"] == str(i)
        )
        assert sum(count for _, count in bars) == len(run.events) == run.idsw
        per_bin = Counter((e.frame - 1) // BIN_FRAMES for e in run.events)
        assert bars == [(b, per_bin[b]) for b in range(len(bars))]
        assert len(bars) == -(-diff.frames_compared // BIN_FRAMES)


def test_the_cue_columns_are_each_switchs_counterfactual(diff: DiffReport, parsed: ReportParser) -> None:
    events = [(run, e) for run in diff.runs.values() for e in run.events]
    assert len(parsed.events) == len(events)
    for (run, event), row, texts in zip(events, parsed.events, parsed.verdict_texts, strict=True):
        assert {c: row[f"data-cf-{c}"] for c in GEOMETRIC_CUES} == dict(event.counterfactual)
        own = own_cue(run)
        assert texts == [
            f"{event.counterfactual[c]} (own)" if c == own else event.counterfactual[c]
            for c in GEOMETRIC_CUES
        ]
        # Re-solved with its own cue, the stage makes the run's own switch.
        assert own is not None and event.counterfactual[own] == "same"


def test_each_runs_aggregate_is_its_counterfactual_counts(diff: DiffReport, parsed: ReportParser) -> None:
    for name, run in diff.runs.items():
        counts = run.counterfactuals
        assert parsed.sentences[name] == counts.sentence()
        for cue in GEOMETRIC_CUES:
            shown = {v: int(parsed.counts[(f"verdict:{cue}:{v}", name)]) for v in VERDICTS}
            assert shown == dict(counts.verdicts[cue])
            assert sum(shown.values()) == counts.switches == len(run.events)
    assert tuple(VERDICT_MEANINGS) == VERDICTS


def test_a_row_per_fragmentation(diff: DiffReport, parsed: ReportParser) -> None:
    rows = [
        (r["data-run"], int(r["data-frame"]), int(r["data-gt"]), r["data-cause"]) for r in parsed.fragments
    ]
    assert rows == [
        (run.name, f.event.frame, f.event.gt_id, f.cause)
        for run in diff.runs.values()
        for f in run.fragments or ()
    ]


def test_every_count_of_a_cause_is_a_filter_of_its_rows(diff: DiffReport, parsed: ReportParser) -> None:
    # One data-cause attribute holds both kinds of cause: their ids must never coincide.
    assert not set(CAUSES) & set(REASONS)
    inputs = {i["id"] for i in parsed.inputs}
    assert set(parsed.labels) <= inputs and RowFilter().input_id in inputs
    names = list(diff.runs)
    for (kind, run), count in parsed.counts.items():
        if kind.startswith(("cause:", "fragment:")) and count != "0":
            assert RowFilter(kind.split(":", 1)[1], names.index(run)).input_id in parsed.labels


def test_the_page_is_self_contained(page: Path, parsed: ReportParser) -> None:
    text = page.read_text()
    assert "<script" not in text.lower() and "://" not in text and "@import" not in text
    assert all(link.startswith("#") for link in parsed.links)
    assert all(link.removeprefix("#") in parsed.ids for link in parsed.links)
    assert re.findall(r"url\((?!#)", text) == []


def test_without_matches_the_report_says_why_it_has_no_timelines() -> None:
    """A diff whose runs' matches are unknown (as of two recordings) still has its bars and verdicts."""
    diff = scene_comparison()
    assert diff.present is None and diff.has_gt
    parsed = parse(render_report(diff, None))
    assert "no-timelines" in parsed.ids and not parsed.lanes and not parsed.markers
    assert sum(int(b["data-count"]) for b in parsed.bars) == sum(len(r.events) for r in diff.runs.values())


# The filter in a real render: each label clicked in turn, and what the browser then shows of the rows
# and markers (the fragmentation rows' <details> opened first, so that they could show).
FILTER_SCRIPT = """
document.querySelectorAll('details').forEach(d => { d.open = true; });
const kind = e => e.tagName === 'TR' ? e.className.split(' ')[0] : 'marker-' + e.classList[1];
const shown = () => [...document.querySelectorAll('tr.event, tr.fragment, a.marker')]
  .filter(e => e.getClientRects().length > 0)
  .map(e => [kind(e), +e.dataset.runIndex, e.dataset.cause, +e.dataset.frame, +e.dataset.gt].join(' '));
const result = {};
for (const input of document.querySelectorAll('.filters input')) {
  document.querySelector(`label[for="${input.id}"]`).click();
  result[input.id] = {checked: input.checked, shown: shown(), height: document.body.scrollHeight};
}
document.querySelector('label[for="filter-all"]').click();
result.again = {shown: shown()};
return result;
"""


def filtered_items(diff: DiffReport) -> list[tuple[str, int, str, int, int]]:
    """(kind, run index, cause, frame, gt id) of everything the filter shows or hides: the rows and the
    timelines' markers."""
    items = []
    for i, run in enumerate(diff.runs.values()):
        for e in run.events:
            items += [(kind, i, switch_cause(e), e.frame, e.gt_id) for kind in ("event", "marker-switch")]
        for f in run.fragments or ():
            items += [
                (kind, i, f.cause, f.event.frame, f.event.gt_id) for kind in ("fragment", "marker-fragment")
            ]
    return items


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_the_css_filter_shows_just_the_chosen_rows_in_chromium(
    diff: DiffReport, page: Path, parsed: ReportParser, tmp_path: Path
) -> None:
    items = filtered_items(diff)
    result = run_in_page(page, tmp_path, FILTER_SCRIPT)
    filters = {
        f.input_id: f
        for c in [None, *{i[2] for i in items}]
        for r in [None, 0, 1, 2]
        for f in [RowFilter(c, r)]
    }
    choices = [i["id"] for i in parsed.inputs]
    assert any(filters[c].cause is not None and filters[c].run_index is not None for c in choices)
    for choice in choices:
        cause, run = filters[choice].cause, filters[choice].run_index
        want = [item for item in items if cause in (None, item[2]) and run in (None, item[1])]
        assert result[choice]["checked"], choice
        assert sorted(result[choice]["shown"]) == sorted(" ".join(map(str, item)) for item in want), choice
        if len(want) < len(items):
            assert result[choice]["height"] < result["filter-all"]["height"], choice
    everything = sorted(" ".join(map(str, item)) for item in items)
    assert sorted(result["filter-all"]["shown"]) == everything == sorted(result["again"]["shown"])


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_chromium_draws_each_lane_in_its_tracks_colours(
    parsed: ReportParser, page: Path, tmp_path: Path
) -> None:
    picture = pictures_png(page, tmp_path / "pictures.png")
    drawn = {tuple(c) for c in np.unique(picture.reshape(-1, 3), axis=0).tolist()}
    # The lanes shown open: those of the objects with a marker (the others are under a closed <details>).
    shown = {int(m["data-gt"]) for m in parsed.markers}
    tracks = {
        t for (gt, _), stretches in parsed.lanes.items() if gt in shown for *_, t in stretches if t != MISSED
    }
    colours = {tuple(c) for c in track_colors(np.array(sorted(tracks))).tolist()}
    assert len(colours) > 5 and colours <= drawn
