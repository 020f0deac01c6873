"""What tracing costs: frames/s of the tracker on a scenario with trace=False and trace=True, per
association cue, printed (not asserted), the traced figure as a ratio to the untraced one in the same
process.

    python benchmarks/bench_tracing.py [--scenario crowd] [--repeats 3]

A traced run computes every geometric cue on every candidate pair (box, mask and voxel IoU, whichever
decides), the counterfactuals' raw material, and builds the trace the recording and the diff read. To
compare with another version of the tracker, run this file with that version first on the path:

    PYTHONPATH=/path/to/other/checkout python benchmarks/bench_tracing.py

(cues the other version does not know are skipped). Perception is computed beforehand (exact synthetic
depth and masks, the box prompts answered and memoised), so the tracker's time alone is timed.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from bench_tracker import scenario_inputs

import tracker
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker

CUES = ("iou2d", "mask_iou", "voxel")


def best_seconds(config: TrackerConfig, frames: list[FrameInputs], repeats: int, trace: bool) -> float:
    """The best of `repeats` runs over the frames, after one untimed run (it answers the box prompts)."""
    best = float("inf")
    for repeat in range(repeats + 1):
        run = GraspTracker(config, trace=trace)
        started = time.perf_counter()
        for inputs in frames:
            run.update(inputs)
        if repeat:
            best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenario", default="crowd")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    frames = scenario_inputs(args.scenario)
    print(
        f"tracker from {tracker.__path__[0]}, {args.scenario}: {len(frames)} frames, best of {args.repeats}"
    )
    for cue in CUES:
        try:
            config = dataclasses.replace(GRASPTRACK, association=cue)
        except (TypeError, ValueError):
            print(f"  {cue:8s} not known to this version")
            continue
        plain = best_seconds(config, frames, args.repeats, trace=False)
        traced = best_seconds(config, frames, args.repeats, trace=True)
        print(
            f"  {cue:8s} untraced {len(frames) / plain:6.1f} frames/s, traced {len(frames) / traced:6.1f} "
            f"frames/s ({traced:.2f} s, {traced / plain:.2f}x the untraced time)"
        )


if __name__ == "__main__":
    main()
