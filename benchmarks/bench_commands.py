"""Whole commands as a user waits for them (printed, not asserted): frames/s as `run` prints them, the
real-footage command on every core against one, the debug loop on cached perception, and start-up.

    python benchmarks/bench_commands.py [--shared ../shared] [--repeats 3] [--frames N] [--parts ...]

Every command runs in a process of its own (its imports, start-up and evaluation are part of the wait),
and each figure is given against a baseline measured in the same call:
- printed: `grasp-viewer run demo|crowd --no-record`, the tracker's frames/s in its first line (the
  perception is the scenario's exact one; the compiled kernels load before the first frame), against
  the same command with `--association iou2d` (no clouds), in turn. Aims (issue 13): 300 / 60 frames/s
  on demo / crowd, "no slower than the sampled clouds" of the tracker that set them. Also the whole
  command's wall seconds against the frames loop it prints ("tracked N frames in S s"): the rest is
  start-up, the ground truth and the evaluation.
- cores: `grasp-viewer run TUD-Stadtmitte` with the offline perception (the Faster R-CNN detections
  given, box-height depth, GrabCut masks, OSNet x0.25 ReID), --no-cache --no-record, on every usable
  core (the default worker pool) against one (GRASP_WORKERS=1 and affinity to one processor), in
  turn: A B A B ..., so that a drift in the machine's speed touches both sides of a pair. Wall and CPU
  seconds and the speed-up, pair by pair and as the median. Aim: >= 1.8x on 2 cores.
- loop: the same command through a perception cache of its own, filled by an untimed run: the run again
  (the baseline: everything comes from the cache) against a run with one tracker parameter changed
  (`--occlusion-alpha 2`: new predicted boxes are segmented, repeats come from the cache). Aim: < 20 s.
- start-up: `grasp-viewer run --help` and `grasp-viewer --help` against `python -c pass` (the
  interpreter's own start-up).

Quote medians: the spread (min-max) says how noisy the machine was.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from processes import Measured, measured

from tracker.perception.workers import usable_cpus

GRASP_VIEWER = [sys.executable, "-m", "grasp_viewer"]
PRINTED_FPS = re.compile(r"\(tracker ([0-9.]+) frames/s\)")
TRACKED_S = re.compile(r"tracked \d+ frames in ([0-9.]+) s")
PARTS = ("printed", "cores", "loop", "start-up")


def spread(values: list[float], unit: str, digits: int = 1) -> str:
    """'median unit (min-max)'."""
    low, mid, high = min(values), statistics.median(values), max(values)
    return f"{mid:.{digits}f} {unit} ({low:.{digits}f}-{high:.{digits}f})"


def in_turn(
    a: Callable[[int], Measured], b: Callable[[int], Measured], repeats: int
) -> list[tuple[Measured, Measured]]:
    """Pairs (A, B), A and B alternating, `repeats` of each."""
    return [(a(i), b(i)) for i in range(repeats)]


def printed_fps(out: Path, repeats: int) -> None:
    print("\nprinted: `run SCENARIO --no-record`, the tracker's frames/s as printed")
    for scenario in ("demo", "crowd"):

        def run(association: str, scenario: str = scenario) -> Callable[[int], Measured]:
            command = [
                *GRASP_VIEWER,
                "run",
                scenario,
                "--no-record",
                "--no-progress",
                "--association",
                association,
            ]
            log = out / f"{scenario}-{association}"
            return lambda i: measured(
                [*command, "--out", str(log)], log / f"run-{i}.log", what=" ".join(command)
            )

        pairs = in_turn(run("voxel"), run("iou2d"), repeats)
        voxel = [float(PRINTED_FPS.search(a.output).group(1)) for a, _ in pairs]
        boxes = [float(PRINTED_FPS.search(b.output).group(1)) for _, b in pairs]
        ratios = [v / b for v, b in zip(voxel, boxes, strict=True)]
        print(
            f"  {scenario:<6} voxel IoU {spread(voxel, 'frames/s', 0)}; "
            f"2D IoU {spread(boxes, 'frames/s', 0)}; ratio {spread(ratios, 'x', 2)}"
        )
        # What the user waits for: the whole command, against the frames loop it prints.
        walls = [a.wall_s for a, _ in pairs]
        tracked = [float(TRACKED_S.search(a.output).group(1)) for a, _ in pairs]
        shares = [100.0 * t / w for t, w in zip(tracked, walls, strict=True)]
        print(
            f"  {'':<6} voxel IoU, the whole command {spread(walls, 's')}, of which the frames loop "
            f"{spread(tracked, 's')} ({spread(shares, '%', 0)} of it)"
        )


def offline_command(shared: Path, frames: int | None) -> list[str]:
    sequence = shared / "data" / "mot15" / "TUD-Stadtmitte"
    model = shared / "data" / "models" / "reid" / "osnet_x0_25_msmt17.onnx"
    for needed in (sequence, model):
        if not needed.exists():
            raise SystemExit(f"{needed} is missing (--shared names the folder that holds data/)")
    command = [
        *GRASP_VIEWER, "run", str(sequence), "--detections", str(sequence / "det" / "det_sort_frcnn.txt"),
        "--detector", "file", "--depth", "box-height", "--masks", "grabcut",
        "--reid", "onnx", "--reid-model", str(model), "--no-record", "--no-progress",
    ]  # fmt: skip
    return command if frames is None else [*command, "--frames", str(frames)]


def every_core(command: list[str], out: Path, repeats: int) -> None:
    cpus = sorted(os.sched_getaffinity(0))
    print(f"\ncores: the real-footage command on {usable_cpus()} cores against 1 (processor {cpus[0]})")
    uncached = [*command, "--no-cache"]

    def run(workers: int | None) -> Callable[[int], Measured]:
        env = {} if workers is None else {"GRASP_WORKERS": str(workers)}
        affinity = None if workers is None else {cpus[0]}
        folder = out / f"cores-{workers or 'all'}"
        return lambda i: measured(
            [*uncached, "--out", str(folder)], folder / f"run-{i}.log", env=env, cpus=affinity, what="run"
        )

    pairs = in_turn(run(None), run(1), repeats)
    for i, (every, one) in enumerate(pairs, 1):
        print(
            f"  pair {i}: every core {every.wall_s:6.1f} s (cpu {every.cpu_s:6.1f} s), one core "
            f"{one.wall_s:6.1f} s (cpu {one.cpu_s:6.1f} s): {one.wall_s / every.wall_s:.2f}x"
        )
    print(f"  speed-up: {spread([one.wall_s / every.wall_s for every, one in pairs], 'x', 2)}")


def debug_loop(command: list[str], out: Path, repeats: int) -> None:
    print("\nloop: the real-footage command again on cached perception, then with one parameter changed")
    env = {"GRASP_CACHE_DIR": str(out / "loop-cache")}

    def run(extra: list[str], name: str) -> Callable[[int], Measured]:
        folder = out / f"loop-{name}"
        return lambda i: measured(
            [*command, *extra, "--out", str(folder)], folder / f"run-{i}.log", env=env, what="run"
        )

    run([], "fill")(0)
    pairs = in_turn(run(["--occlusion-alpha", "2"], "changed"), run([], "same"), repeats)
    changed = [a.wall_s for a, _ in pairs]
    same = [b.wall_s for _, b in pairs]
    ratios = [a / b for a, b in zip(changed, same, strict=True)]
    print(
        f"  --occlusion-alpha 2: {spread(changed, 's')}, peak {max(a.peak_mib for a, _ in pairs):.0f} MiB; "
        f"unchanged: {spread(same, 's')}; ratio {spread(ratios, 'x', 2)}"
    )


def start_up(out: Path, repeats: int) -> None:
    print("\nstart-up: help, against the interpreter's own start-up")
    interpreter = [measured([sys.executable, "-c", "pass"], out / "pass.log").wall_s for _ in range(repeats)]
    print(f"  python -c pass: {spread(interpreter, 's', 2)}")
    for arguments in (["run", "--help"], ["--help"]):
        walls = [measured([*GRASP_VIEWER, *arguments], out / "help.log").wall_s for _ in range(repeats)]
        ratio = statistics.median(walls) / statistics.median(interpreter)
        print(
            f"  grasp-viewer {' '.join(arguments):<10} {spread(walls, 's', 2)}, {ratio:.1f}x the interpreter"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--shared",
        type=Path,
        default=Path(__file__).resolve().parents[2] / "shared",
        help="the folder that holds data/mot15 and data/models (default: ../shared beside the checkout)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="runs of each side (default 3)")
    parser.add_argument("--frames", type=int, default=None, help="TUD-Stadtmitte frames (default: all 179)")
    parser.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated, of {', '.join(PARTS)}")
    args = parser.parse_args()
    parts = args.parts.split(",")
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        parser.error(f"unknown parts {', '.join(unknown)}; choose from {', '.join(PARTS)}")
    with tempfile.TemporaryDirectory(prefix="bench-commands-") as scratch:
        out = Path(scratch)
        if "printed" in parts:
            printed_fps(out, args.repeats)
        if "cores" in parts or "loop" in parts:
            command = offline_command(args.shared, args.frames)
            if "cores" in parts:
                every_core(command, out, args.repeats)
            if "loop" in parts:
                debug_loop(command, out, args.repeats)
        if "start-up" in parts:
            start_up(out, max(args.repeats, 5))


if __name__ == "__main__":
    main()
