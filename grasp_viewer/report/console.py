"""What `grasp-viewer diff` prints: the ID switches per run with each one's counterfactuals, those only one
run makes with the cue values behind each, and where the runs' assignments diverge.

Every table fits an 80-column terminal with nothing cut: causes and verdicts are short codes there, with
their legend (`wide` prints them in full, for a wide terminal or a file); a cell too narrow wraps, never
ends in an ellipsis. Tables stop at MAX_TABLE_ROWS rows; the JSON and the report hold everything."""

from __future__ import annotations

from collections.abc import Mapping

from rich.console import Console
from rich.table import Table

from grasp_viewer.triage.fragment_causes import fragment_counts
from grasp_viewer.triage.model import CAUSE_CODES, CAUSES, REASONS, DiffReport, SwitchEvent
from grasp_viewer.triage.switch_causes import cause_counts
from tracker.trace import CUE_LABELS, GEOMETRIC_CUES

MAX_TABLE_ROWS = 100
"""Rows per terminal table."""
VERDICT_LETTERS = {"kept": "K", "same": "S", "other": "O", "unmatched": "U", "unknown": "-"}
"""A counterfactual verdict (tracker.counterfactual.VERDICTS) as one letter of the 80-column table."""
CUE_CODES = {"iou2d": "2D", "mask_iou": "m", "voxel_iou": "v"}
"""The geometric cues' order in the table's verdict column, by their one- or two-letter names."""
VERDICT_LEGEND = (
    "dec.: the frame the new track took the object, where the switch was decided (CLEAR counts it where "
    "the track is first reported); div.: the frame the runs' assignments of the object diverged from; "
    "2D m v: what 2D IoU, mask IoU and voxel IoU would have done with the switch's detection in its "
    "stage, on the run's own state: K kept the previous track, S the same new track (a run's own cue "
    "always), O another track, U no track in that stage, - unknown (no matrix of that cue)"
)


def _depth(value: float | None) -> str:
    return "–" if value is None or value != value else f"{value:.2f}"


def print_diff(diff: DiffReport, console: Console, *, wide: bool = False) -> None:
    """The whole comparison in the terminal: the runs, their ID switches with causes and counterfactuals,
    the switches only one run makes with their cue values, where the runs diverge. wide: causes and
    verdicts in full instead of codes."""
    names = list(diff.runs)
    summary = Table(title=f"ID switches on {diff.sequence}: {' vs '.join(names)}", title_justify="left")
    for column in ("run", "IDSW", "only in this run", "frames"):
        summary.add_column(column, justify="left" if column == "run" else "right", overflow="fold")
    for name, run in diff.runs.items():
        idsw = "no GT" if run.idsw is None else str(run.idsw)
        summary.add_row(name, idsw, str(len(diff.only_in[name])), str(run.frames))
    console.print(summary)
    differing = ", ".join(
        f"{k} ({' / '.join(str(v) for v in vs.values())})" for k, vs in diff.config_differences().items()
    )
    console.print(f"  the runs differ in: {differing or 'nothing'}", markup=False)
    for name, run in diff.runs.items():
        for stage, counts in run.stages.items():
            console.print(f"  {name} {stage}: {counts.describe()}", markup=False)
        if run.clouds is not None:
            console.print(f"  {name} depth quality: {run.clouds.describe()}", markup=False)
            if run.clouds.degenerate():
                console.print(f"  [yellow]{name}: voxel IoU is degenerate with this depth[/yellow]")
    if diff.has_gt:
        for run in diff.runs.values():
            _print_events(console, run.name, run.events, wide=wide)
        if any(run.events for run in diff.runs.values()):
            if not wide:
                console.print(f"  {VERDICT_LEGEND}", markup=False)
            for run in diff.runs.values():
                if run.events:
                    console.print(f"  {run.name}: {run.counterfactuals.sentence()}", markup=False)
        print_cause_counts(console, {name: run.events for name, run in diff.runs.items()})
        print_fragment_counts(console, diff)
        _print_only_in(console, diff)
    divergence = (
        f"assignments diverge on {len(diff.divergence_frames)} of {diff.frames_compared} frames, first at "
        f"frame {diff.first_divergence}"
        if diff.divergence_frames
        else "assignments never diverge"
    )
    console.print(f"  {divergence}")
    if not diff.has_gt and diff.divergences:
        table = Table(title="where the assignments diverge (no ground truth)", title_justify="left")
        for column in ("first frame", "last frame", "frames", *(f"{n} track" for n in names)):
            table.add_column(column, justify="right", overflow="fold")
        for d in diff.divergences[:MAX_TABLE_ROWS]:
            tracks = [d.track_text(n) for n in names]
            table.add_row(str(d.first_frame), str(d.last_frame), str(d.frames), *tracks)
        console.print(table)
        _more(console, len(diff.divergences))


def _print_events(console: Console, name: str, events: tuple[SwitchEvent, ...], *, wide: bool) -> None:
    if not events:
        console.print(f"  {name}: no ID switches")
        return
    table = Table(title=f"ID switches of {name}", title_justify="left")
    for column in ("frame", "dec.", "GT", "from", "to", "stage", "div.", "only"):
        table.add_column(column, justify="right", overflow="fold")
    table.add_column("cause", justify="left", overflow="fold")
    cues = list(CUE_CODES)
    if wide:
        for cue in cues:
            table.add_column(CUE_LABELS[cue], justify="left", overflow="fold")
    else:
        table.add_column(" ".join(CUE_CODES.values()), justify="left", overflow="fold")
    for e in events[:MAX_TABLE_ROWS]:
        cause = "?" if e.cause is None else e.cause.cause
        verdicts = [e.counterfactual.get(cue, "unknown") for cue in cues]
        cells = [
            str(e.frame),
            str(e.decision_frame),
            str(e.gt_id),
            str(e.prev_track_id),
            str(e.new_track_id),
            e.stage,
            "–" if e.divergence_frame is None else str(e.divergence_frame),
            "yes" if e.only_in_run else "",
            CAUSES.get(cause, cause) if wide else CAUSE_CODES.get(cause, cause),
        ]
        cells += verdicts if wide else [" ".join(VERDICT_LETTERS[v] for v in verdicts)]
        table.add_row(*cells)
    console.print(table)
    _more(console, len(events))


def _print_only_in(console: Console, diff: DiffReport) -> None:
    """One block per event: what happened, then the cues of the pairs that decided it, cue per row, so
    it reads in an 80-column terminal."""
    events = [e for name in diff.runs for e in diff.only_in[name]]
    if not events:
        console.print("  both runs make the same ID switches")
        return
    console.print(f"ID switches only one run makes ({len(events)})", style="bold")
    for e in events[:MAX_TABLE_ROWS]:
        det, occluder = e.detection, e.occluder
        diverged = (
            "never diverged" if e.divergence_frame is None else f"diverged from frame {e.divergence_frame}"
        )
        console.print(
            f"  {e.run}, frame {e.frame}: GT {e.gt_id} went from track {e.prev_track_id} to track "
            f"{e.new_track_id} ({e.stage} at frame {e.decision_frame}); {diverged}",
            markup=False,
        )
        if e.cause is not None:
            detail = f" ({e.cause.detail})" if e.cause.detail else ""
            console.print(f"    cause: {e.cause.label}{detail}", markup=False)
        verdicts = ", ".join(f"{CUE_LABELS[c]} {e.counterfactual.get(c, 'unknown')}" for c in CUE_CODES)
        console.print(f"    with another cue: {verdicts}", markup=False)
        facts = []
        if det is not None:
            facts.append(f"detection {det.row}: depth {_depth(det.depth)}, occlusion {_depth(det.occlusion)}")
        if occluder is not None:
            facts.append(f"occluded by detection {occluder.row} at depth {_depth(occluder.depth)}")
        other = f"track {e.other_track_id} ({e.other_stage})" if e.other_track_id >= 0 else "no track"
        facts.append(f"{e.other_run} gave it {other}")
        console.print("    " + "; ".join(facts), markup=False)
        pairs = [
            (f"new t{e.new_track_id}", e.chosen),
            (f"previous t{e.prev_track_id}", e.previous),
            (f"{e.other_run} t{e.other_track_id}", e.other_chosen),
        ]
        shown = [(label, pair) for label, pair in pairs if pair is not None]
        if not shown:
            continue
        table = Table(box=None, padding=(0, 2), show_edge=False)
        table.add_column("cue", justify="left", overflow="fold")
        for label, pair in shown:
            table.add_column(f"{label} ({pair.stage})", justify="right", overflow="fold")
        for cue in (*GEOMETRIC_CUES, "direction", "appearance", "total"):
            values = [pair.cues.get(cue) for _, pair in shown]
            table.add_row(CUE_LABELS[cue], *("–" if v is None or v != v else f"{v:.3f}" for v in values))
        console.print(table)
    _more(console, len(events))


def print_cause_counts(console: Console, events: dict[str, tuple[SwitchEvent, ...]]) -> None:
    """One row per cause, one column per run: how many of the run's ID switches it explains; each row
    starts with the cause's code, so the table is the legend of the switch tables' cause column."""
    counts = {name: cause_counts(run_events) for name, run_events in events.items()}
    labels = {cause: f"{CAUSE_CODES[cause]}: {label}" for cause, label in CAUSES.items()}
    print_count_table(console, "causes of the ID switches", {**labels, "?": "?: not known"}, counts)


def print_fragment_counts(console: Console, diff: DiffReport) -> None:
    """One row per cause, one column per run: how many of the run's fragmentations (CLEAR's Frag) it
    explains; nothing when the runs' fragmentations are not known."""
    runs = {name: run.fragments for name, run in diff.runs.items() if run.fragments is not None}
    counts = {f"{name} ({len(fragments)})": fragment_counts(fragments) for name, fragments in runs.items()}
    print_count_table(console, "causes of the fragmentations", REASONS, counts)


def print_count_table(
    console: Console, title: str, labels: Mapping[str, str], counts: Mapping[str, Mapping[str, int]]
) -> None:
    """Cause x column (a run) of counts, the causes some column counts, in the labels' order; nothing
    when no column counts any."""
    shown = [c for c in labels if any(n.get(c, 0) for n in counts.values())]
    if not shown:
        return
    table = Table(title=title, title_justify="left")
    table.add_column("cause", justify="left", overflow="fold")
    for column in counts:
        table.add_column(column, justify="right", overflow="fold")
    for cause in shown:
        table.add_row(labels[cause], *(str(n.get(cause, 0)) for n in counts.values()))
    console.print(table)


def _more(console: Console, count: int) -> None:
    if count > MAX_TABLE_ROWS:
        console.print(f"  ... and {count - MAX_TABLE_ROWS} more (see --json or the report)")
