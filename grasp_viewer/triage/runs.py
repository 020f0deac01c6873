"""The runs a diff compares, from `--runs`: two or three geometric cues, each with any other TrackerConfig
changes of its own, on the tracker flags' config.

    --runs iou2d,voxel                      (the default) 2D IoU against voxel IoU
    --runs iou2d,mask_iou,voxel             the three cues: what the mask adds, what depth adds on top
    --runs voxel,voxel:voxel_size=0.05      one cue at two settings
    --runs voxel,voxel:ocr_track_cloud=last_observed:voxel_size=0.1

An item is CUE[:FIELD=VALUE]...: CUE is an association (iou2d, mask_iou, voxel), each FIELD=VALUE a
TrackerConfig field as `--set` takes it. A run is named by its cue and its changes
(`voxel__voxel-size-0.05`), the name its recording, tables and report use.
"""

from __future__ import annotations

import typing

from grasp_viewer.run.choices import TrackerChoice
from grasp_viewer.run.config_fields import parse_settings, short
from tracker.config import Association
from tracker.errors import InputError

DEFAULT_RUNS = "iou2d,voxel"
ASSOCIATIONS: tuple[str, ...] = typing.get_args(Association)


def parse_runs(text: str | None, tracker: TrackerChoice) -> dict[str, TrackerChoice]:
    """Run name -> its tracker, in the order given; InputError naming --runs for anything else."""
    items = [item.strip() for item in (text or DEFAULT_RUNS).split(",")]
    runs: dict[str, TrackerChoice] = {}
    for item in items:
        cue, *settings = item.split(":")
        if cue not in ASSOCIATIONS:
            raise InputError(
                f"--runs {text!r}: {item!r} must start with a cue, one of {', '.join(ASSOCIATIONS)}"
            )
        try:
            changes = parse_settings(settings)
        except InputError as error:
            raise InputError(f"--runs {text!r}: {str(error).removeprefix('--set ')}") from None
        if "association" in changes:
            raise InputError(f"--runs {text!r}: {item!r} sets association twice; its cue is its association")
        variant = "_".join(f"{k.replace('_', '-')}-{short(v)}" for k, v in sorted(changes.items()))
        name = cue if not variant else f"{cue}__{variant}"
        if name in runs:
            raise InputError(f"--runs {text!r}: the run {name!r} is given twice")
        try:
            runs[name] = tracker.with_changes(association=cue, **changes)
        except (ValueError, TypeError) as error:
            raise InputError(f"--runs {text!r}: {item!r}: {error}") from None
    if not 2 <= len(runs) <= 3:
        raise InputError(f"--runs {text!r}: a diff compares two or three runs, not {len(runs)}")
    return runs


def runs_stem(names: typing.Sequence[str]) -> str:
    """'' for the default runs, else `__` and the runs' names joined, for the diff's output names."""
    return "" if list(names) == DEFAULT_RUNS.split(",") else "__" + "_vs_".join(names)
