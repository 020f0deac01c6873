"""The report's pictures and filters say what the diff says: the counterfactual verdicts per switch and
per run, a row per fragmentation; the page stays self-contained, and its CSS-only filter works in
Chromium."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from grasp_viewer.report.counterfactuals import VERDICT_MEANINGS, own_cue
from grasp_viewer.report.diff_report import write_report
from grasp_viewer.report.rows import RowFilter, switch_cause
from grasp_viewer.triage.model import CAUSES, REASONS, DiffReport
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM, run_in_page
from tests.helpers.dance_diff import dance_diff
from tests.helpers.report_html import ReportParser, parse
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
    """Three runs, each with switches of more than one cause and fragmentations: if the tracker changes
    so that the scene no longer has them, the tests below prove less."""
    assert len(diff.runs) == 3
    for run in diff.runs.values():
        assert run.fragments and len({switch_cause(e) for e in run.events}) > 1
    verdicts = {v for run in diff.runs.values() for e in run.events for v in e.counterfactual.values()}
    assert {"kept", "same"} <= verdicts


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


# The filter in a real render: each label clicked in turn, and what the browser then shows of the rows
# (the fragmentation rows' <details> opened first, so that they could show).
FILTER_SCRIPT = """
document.querySelectorAll('details').forEach(d => { d.open = true; });
const shown = () => [...document.querySelectorAll('tr.event, tr.fragment')]
  .filter(e => e.getClientRects().length > 0)
  .map(e => [e.className.split(' ')[0], +e.dataset.runIndex, e.dataset.cause, +e.dataset.frame,
    +e.dataset.gt].join(' '));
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
    """(kind, run index, cause, frame, gt id) of everything the filter shows or hides."""
    items = []
    for i, run in enumerate(diff.runs.values()):
        items += [("event", i, switch_cause(e), e.frame, e.gt_id) for e in run.events]
        items += [("fragment", i, f.cause, f.event.frame, f.event.gt_id) for f in run.fragments or ()]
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
