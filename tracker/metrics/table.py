"""The summary table of an evaluation: HOTA, DetA, AssA, MOTA, IDF1 (x100) and IDSW per sequence and
combined, as `grasp-viewer eval` and `grasp-viewer run` print it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from tracker.metrics.combine import combine_sequences
from tracker.metrics.evaluate import SequenceMetrics

if TYPE_CHECKING:
    from rich.table import Table

PERCENT_COLUMNS = ("HOTA", "DetA", "AssA", "MOTA", "IDF1")
COUNT_COLUMNS = ("IDSW",)
COMBINED = "COMBINED_SEQ"


def metrics_table(
    per_sequence: Mapping[str, SequenceMetrics],
    combined: SequenceMetrics | None = None,
    title: str | None = None,
) -> Table:
    """A rich Table, one row per sequence (sorted by name, as TrackEval prints them) and a COMBINED_SEQ
    row (`combined`, or combine_sequences of the rows when None); percentages to 3 decimals."""
    # rich is imported here, not at module level: tracker/ imports only numpy/scipy at import time.
    from rich.table import Table
    from rich.text import Text

    if combined is None:
        combined = combine_sequences(list(per_sequence.values()))
    # Text, not markup: a title such as a path may hold square brackets.
    table = Table(title=Text(title) if title else None)
    table.add_column("Sequence", no_wrap=True)
    for name in PERCENT_COLUMNS + COUNT_COLUMNS:
        table.add_column(name, justify="right")
    for index, (name, metrics) in enumerate(sorted(per_sequence.items())):
        table.add_row(name, *_cells(metrics), end_section=index == len(per_sequence) - 1)
    table.add_row(COMBINED, *_cells(combined), style="bold")
    return table


def _cells(metrics: SequenceMetrics) -> list[str]:
    percents = [f"{100 * metrics[name]:.3f}" for name in PERCENT_COLUMNS]
    return percents + [str(metrics[name]) for name in COUNT_COLUMNS]
