"""What `run` and `replay --rerun-tracker` print about their runs: a line per sequence, the metrics table."""

from __future__ import annotations

from grasp_viewer.run.service import RunOutcome
from grasp_viewer.support.consoles import make_console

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
    if outcome.voxel_size is not None:
        unit = "m" if outcome.depth_unit == "m" else "relative [0, 255] depth units"
        default = " (the unit's default)" if outcome.config.voxel_size is None else ""
        clouds = f"; {outcome.clouds.describe()}" if outcome.clouds is not None else ""
        console.print(f"  voxels    {outcome.voxel_size:g} {unit}{default}{clouds}")
        if outcome.clouds is not None and outcome.clouds.degenerate():
            console.print(f"  [yellow]{degenerate_warning(outcome)}[/yellow]")
    if outcome.timings is not None:
        for label, text in outcome.timings.lines():
            console.print(f"  {label:<9} {text}")
    if outcome.results_path is not None:
        console.print(f"  results   {outcome.results_path}")
    if outcome.recording_path is not None:
        console.print(f"  recording {outcome.recording_path}")


def degenerate_warning(outcome: RunOutcome) -> str:
    """The one-line warning for a run whose voxel cue cannot grade overlap with its depth."""
    assert outcome.clouds is not None
    stats = outcome.clouds
    share = 100 * stats.degenerate_share
    return (
        f"{outcome.sequence.info.name}: voxel IoU is degenerate with this depth at voxel size "
        f"{outcome.voxel_size:g}: {share:.0f} % of overlapping pairs are exactly 0 or 1, median "
        f"{stats.median_occupied_voxels:g} voxels per object; try another --voxel-size, or "
        "--association iou2d"
    )


def print_metrics(outcomes: list[RunOutcome], title: str) -> None:
    """The metrics table of the runs that were evaluated (nothing when none was)."""
    from tracker.metrics import metrics_table

    per_sequence = {o.sequence.info.name: o.metrics for o in outcomes if o.metrics is not None}
    if per_sequence:
        console.print(metrics_table(per_sequence, title=title))
