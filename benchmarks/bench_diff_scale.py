"""`diff` at 1920x1080 as the sequence grows (printed, not asserted): wall time, peak resident memory,
the report's share of the time and the side-by-side recording's MiB per frame.

    python benchmarks/bench_diff_scale.py [--people 10] [--frames 100,525] [--keep DIR]

The sequence is the `crowd` plaza seen by a 1920 x 1080 camera (bench_tracker.plaza_1080p) with
--people walking back and forth, exported once as a MOTChallenge folder (JPEG images, 16-bit depth and
instance masks, public detections) at the longest length. Each length runs `grasp-viewer diff` on its
first N frames in a process of its own with the exported perception (`--detector public --depth
precomputed --masks precomputed --reid none`) and `--record full`, so a frame is everything the report
and the viewer show. Peak memory is that process's (ru_maxrss); the report's time is write_report's,
taken inside it. Every figure is also given as a ratio to the shortest length, the baseline: memory
that stays bounded whatever the length has a ratio near 1.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from processes import child_command, measured, ran_as_child  # noqa: E402

REPORT_SECONDS = "report seconds: "


def export(folder: Path, people: int, frames: int) -> Path:
    from bench_tracker import plaza_1080p

    from tracker.io.synthetic.export import export_mot_folder
    from tracker.io.synthetic.scenarios import ScenarioSpec
    from tracker.io.synthetic.sequence import SyntheticSequence

    spec = ScenarioSpec("plaza-1080p", "the crowd plaza at 1080p", frames, lambda n: plaza_1080p(people, n))
    return export_mot_folder(SyntheticSequence(spec, frames=frames), folder)


def child(arguments: list[str]) -> None:
    """`grasp-viewer diff ARGUMENTS` with write_report timed (this process is the measured one)."""
    import grasp_viewer.commands.diff as diff_command
    from grasp_viewer.__main__ import main

    write_report = diff_command.write_report

    def timed(*args, **kwargs):
        started = time.perf_counter()
        write_report(*args, **kwargs)
        print(f"{REPORT_SECONDS}{time.perf_counter() - started:.2f}", flush=True)

    diff_command.write_report = timed
    sys.argv = ["grasp-viewer", "diff", *arguments]
    main()


def measured_diff(sequence: Path, frames: int, out: Path) -> dict[str, float]:
    arguments = [
        str(sequence), "--frames", str(frames), "--out", str(out), "--record", "full", "--no-progress",
        "--detector", "public", "--depth", "precomputed", "--depth-dir", str(sequence / "depth"),
        "--masks", "precomputed", "--masks-dir", str(sequence / "masks"), "--reid", "none",
    ]  # fmt: skip
    out.mkdir(parents=True)
    run = measured(
        child_command(__file__, arguments),
        out / "diff.log",
        env={"GRASP_CACHE_DIR": str(out / "cache")},
        what=f"diff of {frames} frames",
    )
    report = next(float(line.split(": ")[1]) for line in run.output.splitlines() if REPORT_SECONDS in line)
    recording = next(out.glob("*__diff.rrd"))
    return {
        "wall_s": run.wall_s,
        "peak_mib": run.peak_mib,
        "report_s": report,
        "mib_per_frame": recording.stat().st_size / 2**20 / frames,
    }


def main() -> None:
    if ran_as_child(child):
        return
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--people", type=int, default=10)
    parser.add_argument("--frames", default="100,525", help="lengths, comma-separated; the first: baseline")
    parser.add_argument("--keep", type=Path, help="export and diff in this folder (kept)")
    args = parser.parse_args()
    lengths = [int(n) for n in args.frames.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-diff-") as scratch:
        folder = args.keep or Path(scratch)
        started = time.perf_counter()
        sequence = export(folder, args.people, max(lengths))
        print(f"exported {sequence.name}: {max(lengths)} frames, 1920x1080, {args.people} people "
              f"({time.perf_counter() - started:.0f} s)")  # fmt: skip
        baseline: dict[str, float] | None = None
        for frames in lengths:
            figures = measured_diff(sequence, frames, folder / f"out-{frames}")
            baseline = baseline or figures
            ratios = {k: f"{figures[k] / baseline[k]:.2f}x" if baseline[k] else "-" for k in figures}
            print(
                f"  diff {frames:5d} frames: {figures['wall_s']:6.0f} s ({ratios['wall_s']}), "
                f"peak {figures['peak_mib']:6.0f} MiB ({ratios['peak_mib']}), "
                f"report {figures['report_s']:5.1f} s ({ratios['report_s']}), "
                f"side-by-side recording {figures['mib_per_frame']:.2f} MiB/frame"
            )


if __name__ == "__main__":
    main()
