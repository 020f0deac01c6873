"""The pieces every HTML page of this tool is made of: one style sheet, escaping, numbers, tables, and the
cause x run table of counts of the split's index (the diff report's counts choose its rows: rows.py).
Pages are one self-contained file each: no scripts, no external resources."""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 24px; color: #222; max-width: 1500px; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 32px; } h3 { font-size: 15px; margin: 8px 0; }
table { border-collapse: collapse; margin: 6px 0 12px; }
td, th { border: 1px solid #ccc; padding: 2px 7px; text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f2f2f2; } td.name, th.name { text-align: left; } tr.total td { font-weight: bold; }
tr.only td { background: #fff3cd; }
td.chosen, th.chosen { background: #c8f0c8; font-weight: bold; }
td.prev, th.prev { background: #f8d7da; }
.card { border: 1px solid #bbb; border-radius: 6px; padding: 12px 16px; margin: 18px 0; }
.figures { display: flex; flex-wrap: wrap; gap: 10px; align-items: flex-start; }
figure { margin: 0; display: table; }
figcaption { display: table-caption; caption-side: bottom; font-size: 12px; color: #555; }
.note { color: #8a5300; } .facts td, .facts th { text-align: left; } .config { columns: 3; font-size: 12px; }
code { font-size: 12px; }
"""


def escape(value: Any) -> str:
    """A value as HTML text."""
    return html.escape(str(value))


def number(value: float | None) -> str:
    """Three decimals, or a dash for a missing or non-finite value."""
    return "–" if value is None or not math.isfinite(value) else f"{value:.3f}"


def table(header: Sequence[str], rows: Iterable[Sequence[str]], classes: str = "", table_id: str = "") -> str:
    """A table from already escaped cells; a header or cell starting with '<' is used as is."""
    head = "".join(h if h.startswith("<") else f"<th>{h}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(c if c.startswith("<") else f"<td>{c}</td>" for c in row) + "</tr>" for row in rows
    )
    attributes = (f' id="{table_id}"' if table_id else "") + (f' class="{classes}"' if classes else "")
    return f"<table{attributes}><tr>{head}</tr>{body}</table>"


def count_table(
    labels: Mapping[str, str],
    columns: Mapping[str, tuple[str, Mapping[str, int]]],
    attribute: str,
    table_id: str = "",
) -> str:
    """Cause x run of counts (run -> its column header and its counts by cause id); each cell carries
    data-<attribute>="run" and data-cause="id" for readers. The causes some run counts, in the labels'
    order; "" when none."""
    shown = [c for c in labels if any(counts.get(c, 0) for _, counts in columns.values())]
    if not shown:
        return ""
    header = ['<th class="name">cause</th>', *(escape(title) for title, _ in columns.values())]
    rows = [
        [f'<td class="name">{escape(labels[c])}</td>']
        + [
            f'<td data-{attribute}="{escape(name)}" data-cause="{c}">{counts.get(c, 0)}</td>'
            for name, (_, counts) in columns.items()
        ]
        for c in shown
    ]
    return table(header, rows, table_id=table_id)
