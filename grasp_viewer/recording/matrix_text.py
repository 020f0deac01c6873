"""A stage's cue matrices as text to read in the viewer: the numbers the heat maps colour, with the
detection row and track id of every cell, and the decisions marked.

One Markdown document per stage and frame (a TextDocument beside the heat maps), one table per cue:
rows `d<row>` (input detection rows), columns `t<id>` (track ids), values to 3 decimals. A matched pair
is **bold**; a pair the solver chose but the gate rejected is struck through (~~0.123~~); a pair below
the gate (the geometric cue under iou_threshold) carries a trailing `·`. The same marks as `replay
--frame` and the report, as text.
"""

from __future__ import annotations

import numpy as np

from tracker.trace import StageTrace

DECIMALS = 3
BELOW_GATE = "·"


def _row_templates(stage: StageTrace) -> list[str]:
    """Per detection row, its table line as a printf template of the row's values: each cell `%.3f`
    with the decision marks, the same for every cue of the stage (the gate and decisions are the
    stage's). Python's % fills a whole row in one call, where formatting cell by cell would cost ~1 µs a
    cell: a stage at MOT20 density has 150 x 150 cells per cue."""
    cell = f"%.{DECIMALS}f"
    formats = np.where(stage.gate, cell, cell + BELOW_GATE).astype(object)
    rows = {int(d): i for i, d in enumerate(stage.det_rows)}
    cols = {int(t): j for j, t in enumerate(stage.track_ids)}
    for pairs, left, right in ((stage.matches, "**", "**"), (stage.rejected, "~~", "~~")):
        for det, track in pairs.tolist():
            if det in rows and track in cols:
                i, j = rows[det], cols[track]
                formats[i, j] = f"{left}{formats[i, j]}{right}"
    return [
        f"| d{int(d)} | " + " | ".join(row) + " |" for d, row in zip(stage.det_rows, formats, strict=True)
    ]


def stage_markdown(stage: StageTrace) -> str:
    """The stage's cue tables (see the module docstring)."""
    how = "one-hit shortcut" if stage.shortcut else "solver"
    lines = [
        f"**{stage.name}** stage: {len(stage.matches)} matched, {len(stage.rejected)} rejected by the "
        f"gate ({how}; gate on {stage.geometric_cue}). **bold** matched, ~~struck~~ rejected, "
        f"`{BELOW_GATE}` below the gate.",
    ]
    header = "| det | " + " | ".join(f"t{int(t)}" for t in stage.track_ids) + " |"
    rule = "|---:|" + "---:|" * stage.track_ids.size
    templates: list[str] | None = None
    for cue, values in stage.cues.items():
        lines += ["", f"**{cue}**", ""]
        if values.size == 0:
            lines.append("(no pairs)")
            continue
        templates = templates or _row_templates(stage)
        lines += [header, rule]
        lines += [template % tuple(row) for template, row in zip(templates, values.tolist(), strict=True)]
    return "\n".join(lines) + "\n"
