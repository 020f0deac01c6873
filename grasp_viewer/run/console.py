"""What `run` and `replay --rerun-tracker` print about their runs: a line per sequence, the metrics table."""

from __future__ import annotations

import numpy as np

from grasp_viewer.run.service import RunOutcome
from grasp_viewer.support.consoles import make_console
from tracker.trace import CUE_LABELS, GEOMETRIC_CUE
from tracker.voxel_edge import describe_rule

console = make_console()

# Prompts are counted per box (the tracker prompts several boxes a frame), the rest per frame.
_CACHED_UNITS = {"prompts": "boxes"}


def print_outcome(outcome: RunOutcome) -> None:
    """A run in a few lines: frames and speed, perception seconds, clouds, timings, where its outputs went."""
    cached = {k: v for k, v in outcome.perception_cached.items() if v}
    computed = {k: s for k, s in outcome.perception_seconds.items() if s > 0}
    perception = ", ".join(f"{k} {s:.1f} s" for k, s in computed.items()) or "nothing computed"
    if cached:
        counts = ", ".join(f"{k} {n} {_CACHED_UNITS.get(k, 'frames')}" for k, n in cached.items())
        perception += f" (cached: {counts})"
    state = "interrupted after" if outcome.interrupted else "tracked"
    name, seconds = outcome.sequence.info.name, outcome.total_seconds
    console.print(
        f"{name}: {state} {outcome.frames_done} frames in {seconds:.1f} s "
        f"(tracker {outcome.tracker_fps:.0f} frames/s); perception: {perception}"
    )
    if outcome.camera_note:
        console.print(f"  [yellow]{outcome.camera_note}[/yellow]")
    if outcome.voxel_sizes:
        clouds = f"; {outcome.clouds.describe()}" if outcome.clouds is not None else ""
        console.print(f"  voxels    {voxel_line(outcome)}{clouds}")
        if outcome.clouds is not None and outcome.clouds.degenerate():
            console.print(f"  [yellow]{degenerate_warning(outcome)}[/yellow]")
    if outcome.stages:
        for k, (name, counts) in enumerate(outcome.stages.items()):
            console.print(f"  {'stages' if k == 0 else '':<9} {name:<4} {counts.describe()}")
        for warning in stage_warnings(outcome):
            console.print(f"  [yellow]{warning}[/yellow]")
    if outcome.timings is not None:
        for label, text in outcome.timings.lines():
            console.print(f"  {label:<9} {text}")
    if outcome.results_path is not None:
        console.print(f"  results   {outcome.results_path}")
    if outcome.recording_path is not None:
        console.print(f"  recording {outcome.recording_path}")


def voxel_line(outcome: RunOutcome) -> str:
    """The voxel edge the run used and how it was chosen: '0.2 m (voxel_size)', or per frame from the
    objects' depth: '0.031 m median per frame (0.024-0.040 m): 3 px at the median depth ...'."""
    rule = describe_rule(outcome.config, outcome.depth_unit)
    if outcome.config.voxel_size is not None or outcome.depth_unit == "relative255":
        return rule
    edges = np.array(outcome.voxel_sizes)
    spread = f"{edges.min():.3g}-{edges.max():.3g} m"
    return f"{np.median(edges):.3g} m median per frame ({spread}): {rule}"


def degenerate_warning(outcome: RunOutcome) -> str:
    """The one-line warning for a run whose voxel cue cannot grade overlap with its depth."""
    assert outcome.clouds is not None
    stats = outcome.clouds
    share = 100 * stats.degenerate_share
    return (
        f"{outcome.sequence.info.name}: voxel IoU is degenerate with this depth at voxel size "
        f"{np.median(outcome.voxel_sizes):.3g}: {share:.0f} % of overlapping pairs are exactly 0 or 1, "
        "median "
        f"{stats.median_occupied_voxels:g} voxels per object; try another --voxel-size, or "
        "--association iou2d"
    )


def stage_warnings(outcome: RunOutcome) -> list[str]:
    """One line per stage whose boxes offered candidates that its cue let none of through: a stage that
    cannot match (OCR with clouds from another frame's relative depth is the known case)."""
    config, lines = outcome.config, []
    cue = GEOMETRIC_CUE[config.association]
    for name, counts in outcome.stages.items():
        if not counts.cannot_match:
            continue
        hint = ""
        if name == "ocr" and config.association != "iou2d" and config.ocr_track_cloud == "last_observed":
            hint = (
                "; OCR compares with each track's last observed shape, from another frame's depth: try "
                "--ocr-track-cloud last_box_mask"
            )
        lines.append(
            f"{outcome.sequence.info.name}: the {name} stage's {CUE_LABELS[cue]} let none of its "
            f"{counts.box_candidates} box candidates (2D IoU >= {config.iou_threshold:g}) through: it "
            f"cannot match{hint}"
        )
    return lines


def print_metrics(outcomes: list[RunOutcome], title: str) -> None:
    """The metrics table of the runs that were evaluated (nothing when none was)."""
    from tracker.metrics import metrics_table

    per_sequence = {o.sequence.info.name: o.metrics for o in outcomes if o.metrics is not None}
    if per_sequence:
        console.print(metrics_table(per_sequence, title=title))
