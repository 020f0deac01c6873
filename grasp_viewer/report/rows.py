"""The report's event rows (ID switches, fragmentations) and the markers that stand for them in the
timelines: their ids, which the markers link to, and a filter that shows only some of them, in CSS alone.

The filter is one group of hidden radio inputs: `all` (checked), a cause, a run, or a cause in a run.
Labels for them sit anywhere in the page (the cause x run count tables, the bar above the switch
table); a `body:has(#input:checked)` rule per input hides every row and marker the choice leaves out.
Rows and markers carry data-cause and data-run-index (the run's position, so that run names, which may
hold any character, never enter the style sheet).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from grasp_viewer.report.html import escape, table
from grasp_viewer.triage.model import ExplainedFragment, SwitchEvent

UNKNOWN_CAUSE = "?"
"""The data-cause of a switch whose cause is unknown."""
FILTERED = "tr.event, tr.fragment, a.marker"
"""What the filter shows or hides."""


def switch_row_id(run_index: int, event: SwitchEvent) -> str:
    return f"switch-row-{run_index}-{event.frame}-{event.gt_id}"


def fragment_row_id(run_index: int, fragment: ExplainedFragment) -> str:
    return f"fragment-row-{run_index}-{fragment.event.frame}-{fragment.event.gt_id}"


def switch_cause(event: SwitchEvent) -> str:
    """The event's cause id, UNKNOWN_CAUSE when it has none."""
    return UNKNOWN_CAUSE if event.cause is None else event.cause.cause


@dataclass(frozen=True)
class RowFilter:
    """One choice of the rows shown: those of a cause, of a run, of a cause in a run, or (neither) all."""

    cause: str | None = None
    run_index: int | None = None

    @property
    def input_id(self) -> str:
        parts = ["filter"]
        if self.cause is not None:
            # Cause ids are identifiers (CAUSES, REASONS) but for the unknown cause's "?".
            parts.append("cause-" + ("unknown" if self.cause == UNKNOWN_CAUSE else self.cause))
        if self.run_index is not None:
            parts.append(f"run-{self.run_index}")
        return "-".join(parts) if len(parts) > 1 else "filter-all"

    @property
    def shown(self) -> str:
        """The attribute selector of what it shows ("" for all)."""
        cause = "" if self.cause is None else f'[data-cause="{self.cause}"]'
        run = "" if self.run_index is None else f'[data-run-index="{self.run_index}"]'
        return cause + run

    def rules(self) -> str:
        checked = f"body:has(#{self.input_id}:checked)"
        chosen = f'{checked} label[for="{self.input_id}"] {{ background: #333; color: #fff; }}'
        if not self.shown:
            return chosen
        return f"{checked} :is({FILTERED}):not({self.shown}) {{ display: none; }}\n{chosen}"


ALL = RowFilter()


def row_filters(causes_by_run: Sequence[Mapping[str, int]]) -> list[RowFilter]:
    """`all`, each cause any run counts, each run, and each cause in each run that counts it
    (causes_by_run: each run's cause -> count, switches and fragmentations together)."""
    causes = list(dict.fromkeys(c for counts in causes_by_run for c, n in counts.items() if n))
    pairs = [RowFilter(c, i) for c in causes for i, counts in enumerate(causes_by_run) if counts.get(c, 0)]
    runs = [RowFilter(None, i) for i in range(len(causes_by_run))]
    return [ALL, *(RowFilter(c) for c in causes), *runs, *pairs]


def filter_inputs(filters: Iterable[RowFilter]) -> str:
    """The hidden radio inputs, `all` checked."""
    inputs = "".join(
        f'<input type="radio" name="row-filter" id="{f.input_id}"{" checked" if f == ALL else ""}>'
        for f in filters
    )
    return f'<div class="filters">{inputs}</div>'


def filter_style(filters: Iterable[RowFilter]) -> str:
    """The style sheet of the filter: the inputs hidden, a label that chooses shown as a control, the
    checked one dark, and what each input leaves out hidden; a row a link leads to is shown whatever the
    filter (a marker's link into a hidden row would otherwise go nowhere)."""
    rules = [f.rules() for f in filters]
    return "\n".join(
        [
            # Fixed: a label's click focuses its input, which would scroll the page to an input placed in it.
            ".filters { position: fixed; top: 0; left: 0; width: 1px; height: 1px; overflow: hidden; "
            "opacity: 0; }",
            "label.filter { cursor: pointer; padding: 0 4px; border-radius: 3px; text-decoration: underline"
            " dotted; }",
            "tr.event:target, tr.fragment:target { display: table-row !important; }",
            "tr:target td { background: #ffe08a; }",
            *rules,
        ]
    )


def filter_label(choice: RowFilter, text: str, title: str = "") -> str:
    hint = f' title="{escape(title)}"' if title else ""
    return f'<label class="filter" for="{choice.input_id}"{hint}>{text}</label>'


def filter_bar(runs: Sequence[str]) -> str:
    """Show: all, or one run's rows (a cause, or a cause in a run: the count tables' labels)."""
    chips = [filter_label(ALL, "all", "every row and marker")]
    chips += [
        filter_label(RowFilter(None, i), escape(name), f"only {name}'s rows and markers")
        for i, name in enumerate(runs)
    ]
    return (
        f'<p class="filter-bar">Show: {" · ".join(chips)} — or a cause, or a cause in one run, in the '
        "tables of causes (click a count).</p>"
    )


def filter_count_table(
    labels: Mapping[str, str],
    columns: Sequence[tuple[int, str, str, Mapping[str, int]]],
    attribute: str,
    offered: set[RowFilter],
) -> str:
    """Cause x run of counts whose causes, runs and non-zero counts are labels of the filter (those
    `offered`); columns: each run's index and name, its column header and its counts by cause. Each
    cell carries data-<attribute>="run" and data-cause="id" for readers. The causes some run counts, in
    the labels' order; "" when none."""
    shown = [c for c in labels if any(counts.get(c, 0) for *_, counts in columns)]
    if not shown:
        return ""

    def label(choice: RowFilter, text: str, title: str) -> str:
        return filter_label(choice, text, title) if choice in offered else text

    header = ['<th class="name">cause</th>']
    header += [
        f"<th>{label(RowFilter(None, i), escape(title), f'only {name}')}</th>"
        for i, name, title, _ in columns
    ]
    rows = []
    for cause in shown:
        text = escape(labels[cause])
        row = [f'<td class="name">{label(RowFilter(cause), text, f"only {labels[cause]}, every run")}</td>']
        for i, name, _, counts in columns:
            count = counts.get(cause, 0)
            cell = label(RowFilter(cause, i), str(count), f"only {labels[cause]} in {name}") if count else "0"
            row.append(f'<td data-{attribute}="{escape(name)}" data-cause="{cause}">{cell}</td>')
        rows.append(row)
    return table(header, rows)
