"""Would another cue have kept the identity? The counterfactuals in the report: per ID switch, where its
detection would have gone had each geometric cue decided the switching stage on the run's own state
(SwitchEvent.counterfactual), a column per cue of the switch table; per run, how many of its switches
each cue would have kept (CounterfactualCounts), as its sentence and a cue x verdict table."""

from __future__ import annotations

from grasp_viewer.report.html import escape, table
from grasp_viewer.triage.model import DiffReport, RunSummary, SwitchEvent
from tracker.counterfactual import VERDICTS
from tracker.trace import CUE_LABELS, GEOMETRIC_CUE, GEOMETRIC_CUES

VERDICT_MEANINGS = {
    "kept": "stayed with its previous track: this cue would have avoided the switch",
    "same": "gone to the same new track (for a birth: started a track again): the same switch",
    "other": "gone to another track",
    "unmatched": "matched no track in its stage (the later stages, not re-run, might have taken it)",
    "unknown": "unknown: the stage has no matrix of this cue (no masks or clouds on this input)",
}
"""tracker.counterfactual.Verdict's meanings, in VERDICTS order, for readers of the report."""

VERDICT_STYLE = """
td.verdict { text-align: left; white-space: nowrap; }
td.verdict.kept { background: #c8f0c8; font-weight: bold; }
td.verdict.other { background: #fde2c4; } td.verdict.unmatched, td.verdict.unknown { color: #777; }
td.verdict.own { font-style: italic; color: #777; }
.counterfactuals { display: flex; flex-wrap: wrap; gap: 8px 28px; }
.counterfactuals p { max-width: 420px; margin: 2px 0; }
"""
OWN_TITLE = "the run's own cue: re-solved with it, the stage makes the run's own decision"


def own_cue(run: RunSummary) -> str | None:
    """The geometric cue that decides the run's stages (its association's), None when unknown."""
    return GEOMETRIC_CUE.get(str(run.config.get("association")))


def verdict_headers() -> list[str]:
    return [
        f'<th title="where the detection would have gone with {CUE_LABELS[cue]}">{CUE_LABELS[cue]}</th>'
        for cue in GEOMETRIC_CUES
    ]


def verdict_cells(event: SwitchEvent, own: str | None) -> list[str]:
    """One cell per geometric cue: its verdict ("–" when none was computed), the run's own cue marked."""
    cells = []
    for cue in GEOMETRIC_CUES:
        verdict = event.counterfactual.get(cue)
        if verdict is None:
            cells.append('<td class="verdict">–</td>')
            continue
        title = f"with {CUE_LABELS[cue]} the detection would have {VERDICT_MEANINGS[verdict]}"
        mine = cue == own
        css = f"verdict {verdict}" + (" own" if mine else "")
        text = f"{verdict} (own)" if mine else verdict
        cells.append(f'<td class="{css}" title="{escape(OWN_TITLE if mine else title)}">{text}</td>')
    return cells


def verdict_attributes(event: SwitchEvent) -> str:
    """data-cf-<cue>="verdict" of each cue with a verdict, for readers of the page."""
    return "".join(f' data-cf-{cue}="{v}"' for cue, v in event.counterfactual.items())


def verdict_legend() -> str:
    meanings = "; ".join(f"<b>{v}</b>: {escape(m)}" for v, m in VERDICT_MEANINGS.items())
    return (
        '<p class="note">The cue columns: each geometric cue substituted for the run\'s own in the stage '
        f"that made the switch, on the run's own state at that frame. The detection would have: {meanings}. "
        "The run's own cue is marked (own).</p>"
    )


def _run_table(name: str, run: RunSummary) -> str:
    counts = run.counterfactuals
    own = own_cue(run)
    header = ['<th class="name">cue</th>', *VERDICTS]
    rows = [
        [f'<td class="name">{escape(CUE_LABELS[cue])}{" (own)" if cue == own else ""}</td>']
        + [
            f'<td data-cf-run="{escape(name)}" data-cue="{cue}" data-verdict="{v}">'
            f"{counts.verdicts[cue][v]}</td>"
            for v in VERDICTS
        ]
        for cue in GEOMETRIC_CUES
    ]
    return (
        f'<div><h3>{escape(name)}</h3><p data-cf-sentence="{escape(name)}">{escape(counts.sentence())}</p>'
        f"{table(header, rows)}</div>"
    )


def counterfactual_summary(diff: DiffReport) -> str:
    """Per run: its sentence and its cue x verdict table of counts."""
    runs = "".join(_run_table(name, run) for name, run in diff.runs.items())
    return f'<h3>Would another cue have kept the identity?</h3><div class="counterfactuals">{runs}</div>'
