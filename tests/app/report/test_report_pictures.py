"""The report's pictures and filters say what the diff says: the counterfactual verdicts per switch and
per run."""

from __future__ import annotations

from pathlib import Path

import pytest

from grasp_viewer.report.counterfactuals import VERDICT_MEANINGS, own_cue
from grasp_viewer.report.diff_report import write_report
from grasp_viewer.triage.model import DiffReport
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
    """Three runs, each with switches: if the tracker changes so that the scene no longer has them, the
    tests below prove less."""
    assert len(diff.runs) == 3
    assert all(run.events for run in diff.runs.values())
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
