"""Recordings at crowd density (printed, not asserted): MiB per frame, how fast they are written, and the
native viewer's time and memory to open them.

    python benchmarks/bench_record_density.py [--people 150] [--frames 60] [--no-viewer] [--keep DIR]

Two scenes, each tracked by `grasp-viewer run` in a process of its own:
- `crowd`: the synthetic scenario (50 people, 960 x 540, 120 frames) on its exact perception;
- the crowd plaza at 1920 x 1080 with --people people (150: MOT20 density; bench_tracker.plaza_1080p),
  exported as a MOTChallenge folder and tracked on the exported perception (public detections,
  precomputed depth and masks, no ReID), as bench_diff_scale does.

Each scene runs with `--record off` (the baseline, after an untimed run that fills the perception
cache), then `--record light` and `--record full`: the run's wall time and peak memory, as ratios to the
baseline; the recording's MiB per frame; and frames/s written, the frames over the seconds spent in
RecordingWriter.log_frame and close (timed inside the run: the tracker's and the perception's time, and
the rendering or reading of the images it is given, left out). Then `grasp-viewer
view REC --frame LAST --screenshot` opens each recording in the headless native viewer (it needs a
Vulkan driver, e.g. Mesa's lavapipe; --no-viewer leaves it out): the seconds to load it, seek to the
last frame and save the picture, and the peak memory, the viewer's included. Aim (issue 13): `light`
under 1 MiB per frame at MOT20 density.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from bench_diff_scale import export
from processes import Measured, child_command, measured, ran_as_child

GRASP_VIEWER = [sys.executable, "-m", "grasp_viewer"]
WRITER_SECONDS = "recording writer seconds: "
MODES = ("light", "full")


def child(arguments: list[str]) -> None:
    """`grasp-viewer run ARGUMENTS` with the recording writer's own time measured and printed."""
    from grasp_viewer.__main__ import main
    from grasp_viewer.recording import writer as recording

    spent = [0.0]

    def timed(method):
        def call(*args, **kwargs):
            started = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - started

        return call

    recording.RecordingWriter.log_frame = timed(recording.RecordingWriter.log_frame)
    recording.RecordingWriter.close = timed(recording.RecordingWriter.close)
    sys.argv = ["grasp-viewer", "run", *arguments]
    try:
        main()
    finally:
        print(f"{WRITER_SECONDS}{spent[0]:.3f}", flush=True)


def tracked(
    scene: str, arguments: list[str], mode: str, out: Path, run_name: str = ""
) -> tuple[Measured, Path | None]:
    """`grasp-viewer run ARGUMENTS --record MODE` in out/SCENE-MODE (or out/RUN_NAME), through the
    perception cache out/cache; its measurement and its recording."""
    folder = out / (run_name or f"{scene}-{mode}")
    arguments = [*arguments, "--record", mode, "--no-progress", "--out", str(folder)]
    # The baseline runs as users run it: the child imports the writer (and Rerun) to time it.
    command = [*GRASP_VIEWER, "run", *arguments] if mode == "off" else child_command(__file__, arguments)
    env = {"GRASP_CACHE_DIR": str(out / "cache")}
    run = measured(command, folder / "run.log", env=env, what=f"run {scene} --record {mode}")
    recordings = list(folder.glob("*.rrd"))
    return run, recordings[0] if recordings else None


def viewed(recording: Path, frame: int) -> Measured:
    picture = recording.with_suffix(".png")
    command = [*GRASP_VIEWER, "view", str(recording), "--frame", str(frame), "--screenshot", str(picture)]
    return measured(command, recording.with_suffix(".view.log"), what=f"view {recording.name}")


def bench_scene(title: str, scene: str, arguments: list[str], frames: int, out: Path, viewer: bool) -> None:
    print(f"\n{title}: {frames} frames")
    tracked(scene, arguments, "off", out, f"{scene}-warm-up")
    baseline, _ = tracked(scene, arguments, "off", out)
    print(f"  --record off    run {baseline.wall_s:6.1f} s, peak {baseline.peak_mib:6.0f} MiB (the baseline)")
    for mode in MODES:
        run, recording = tracked(scene, arguments, mode, out)
        assert recording is not None, f"run {scene} --record {mode} wrote no recording"
        writer = next(
            float(line.split(": ")[1]) for line in run.output.splitlines() if WRITER_SECONDS in line
        )
        written = f"{frames / writer:6.1f} frames/s written" if writer else "nothing written"
        mib = recording.stat().st_size / 2**20 / frames
        line = (
            f"  --record {mode:<6} run {run.wall_s:6.1f} s ({run.wall_s / baseline.wall_s:4.2f}x), "
            f"peak {run.peak_mib:6.0f} MiB ({run.peak_mib / baseline.peak_mib:4.2f}x); "
            f"{mib:6.3f} MiB/frame, {written}"
        )
        if viewer:
            opened = viewed(recording, frames)
            line += f"; viewer: opened in {opened.wall_s:5.1f} s, peak {opened.peak_mib:6.0f} MiB"
        print(line)
        if mode == "light":
            print(f"    aim light < 1 MiB/frame: {'met' if mib < 1.0 else 'NOT met'} ({mib:.3f} MiB)")


def main() -> None:
    if ran_as_child(child):
        return
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--people", type=int, default=150, help="people on the 1080p plaza (default 150)")
    parser.add_argument("--frames", type=int, default=60, help="frames of the 1080p plaza (default 60)")
    parser.add_argument("--no-viewer", action="store_true", help="leave out opening the recordings")
    parser.add_argument("--keep", type=Path, help="export, run and record in this folder (kept)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-density-") as scratch:
        out = args.keep or Path(scratch)
        bench_scene("crowd (50 people, 960x540)", "crowd", ["crowd"], 120, out, not args.no_viewer)
        started = time.perf_counter()
        sequence = export(out / "export", args.people, args.frames)
        print(
            f"\nexported {sequence.name}: 1920x1080, {args.people} people "
            f"({time.perf_counter() - started:.0f} s)"
        )
        plaza = [
            str(sequence), "--detector", "public", "--reid", "none",
            "--depth", "precomputed", "--depth-dir", str(sequence / "depth"),
            "--masks", "precomputed", "--masks-dir", str(sequence / "masks"),
        ]  # fmt: skip
        title = f"the plaza at 1920x1080, {args.people} people"
        bench_scene(title, "plaza", plaza, args.frames, out, not args.no_viewer)


if __name__ == "__main__":
    main()
