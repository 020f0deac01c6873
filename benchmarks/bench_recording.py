"""Recording overhead and size per frame (printed, not asserted), at 960x540 and 1920x1080.

Content: the walkers scene of tests/helpers/walkers.py with 12 people-like objects, an image with
texture and noise (sigma 6 grey levels), a ground-plane depth map with 2 mm noise, clouds on
every 3rd pixel row and column (cloud_stride 3). For each size, in one process:

- the tracker alone with trace off and with trace on (the baselines);
- RecordingWriter in light and full mode: CPU ms per frame of log_frame (encoding included; all
  threads, since the SDK compresses and writes in its own) and its wall time, close() spread over the
  frames (the last send, flush and footer), frames/s written counting both (CPU), and MiB per frame
  (file minus an empty recording); the ratios compare log_frame CPU with the tracker's;
- light and full mode without the cue matrices as text (matrix_text), to show what they cost;
- full mode with the other depth storages (PNG-16 vs raw uint16 with LZ4, full-resolution vs strided)
  and JPEG qualities, to show what the default costs and saves.

Aims (issue 4): full at 1080p under 1 MiB per frame and at least 10 frames/s written; light adds under
10% to the tracker's time.

Run: python benchmarks/bench_recording.py [--frames 60] [--repeats 3] [--sizes 960x540,1920x1080]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

# The scene is the tests' (tests/helpers/walkers.py); benchmarks run from a checkout, whose root holds it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_viewer.recording.writer import JPEG_QUALITY, DepthStorage, RecordingWriter
from tests.helpers.walkers import SCENE_CONFIG, TracedRun, traced_run
from tracker.grasptrack import GraspTracker

MIB = 1024 * 1024
CONFIG = SCENE_CONFIG.replace(cloud_stride=3, max_age=30)
DEFAULT_DEPTH = DepthStorage()


@dataclass(frozen=True)
class Variant:
    name: str
    mode: str
    depth: DepthStorage = DEFAULT_DEPTH
    jpeg_quality: int = JPEG_QUALITY
    matrix_tables: bool = True


VARIANTS = (
    Variant("light", "light"),
    Variant("light, without the cue matrices as text", "light", matrix_tables=False),
    Variant("full (default: PNG-16, width <= 960, JPEG q80)", "full"),
    Variant("full, without the cue matrices as text", "full", matrix_tables=False),
    Variant("full, PNG-16 depth at full resolution", "full", DepthStorage("png", max_width=100_000)),
    Variant("full, raw u16 depth at full resolution", "full", DepthStorage("raw", max_width=100_000)),
    Variant("full, raw u16 depth, width <= 960", "full", DepthStorage("raw")),
    Variant("full, JPEG q70", "full", jpeg_quality=70),
    Variant("full, JPEG q90", "full", jpeg_quality=90),
)


@dataclass(frozen=True)
class Timing:
    cpu_ms: float
    """CPU time per frame (all threads of the process: the SDK compresses and writes in its own)."""
    wall_ms: float


def best(samples: list[Timing]) -> Timing:
    """The least disturbed of repeated runs (the machine may be shared)."""
    return Timing(min(t.cpu_ms for t in samples), min(t.wall_ms for t in samples))


def tracker_time(run: TracedRun, trace: bool) -> Timing:
    tracker = GraspTracker(run.config, trace=trace)
    cpu, wall = time.process_time(), time.perf_counter()
    for frame in run.frames:
        tracker.update(frame.inputs)
    count = len(run.frames)
    return Timing(1000.0 * (time.process_time() - cpu) / count, 1000.0 * (time.perf_counter() - wall) / count)


def empty_size(folder: Path, run: TracedRun, mode: str) -> int:
    path = folder / f"empty-{mode}.rrd"
    with RecordingWriter(
        path, sequence=run.sequence, config=run.config.to_dict(), camera=run.camera, mode=mode
    ):
        pass
    return path.stat().st_size


def record(folder: Path, run: TracedRun, variant: Variant) -> tuple[Timing, Timing, float]:
    """Per frame: log_frame time, and close() time spread over the frames (opening excluded); MiB."""
    path = folder / "run.rrd"
    writer = RecordingWriter(
        path,
        sequence=run.sequence,
        config=run.config.to_dict(),
        camera=run.camera,
        mode=variant.mode,
        depth_storage=variant.depth,
        jpeg_quality=variant.jpeg_quality,
        matrix_tables=variant.matrix_tables,
    )
    count = len(run.frames)
    cpu, wall = time.process_time(), time.perf_counter()
    for frame in run.frames:
        writer.log_frame(
            frame.index,
            frame.result.trace,
            image=frame.image,
            depth=frame.inputs.depth,
            masks=frame.inputs.masks,
        )
    logged = Timing(
        1000.0 * (time.process_time() - cpu) / count, 1000.0 * (time.perf_counter() - wall) / count
    )
    cpu, wall = time.process_time(), time.perf_counter()
    writer.close()
    closed = Timing(
        1000.0 * (time.process_time() - cpu) / count, 1000.0 * (time.perf_counter() - wall) / count
    )
    size = path.stat().st_size - empty_size(folder, run, variant.mode)
    return logged, closed, size / MIB / count


def bench_size(width: int, height: int, frames: int, repeats: int) -> None:
    started = time.perf_counter()
    run = traced_run(
        frames=frames, width=width, height=height, walkers=12, config=CONFIG, depth_noise_m=0.002
    )
    tracks = np.mean([len(f.result.trace.tracks) for f in run.frames[1:]])
    points = np.mean([t.cloud.shape[0] for f in run.frames[1:] for t in f.result.trace.tracks])
    print(
        f"\n{width}x{height}: {frames} frames, {tracks:.1f} tracks/frame, {points:.0f} points/cloud "
        f"(scene rendered and traced in {time.perf_counter() - started:.1f} s); best of {repeats}"
    )
    plain = best([tracker_time(run, trace=False) for _ in range(repeats)])
    traced = best([tracker_time(run, trace=True) for _ in range(repeats)])
    print(f"  tracker, trace off: cpu {plain.cpu_ms:6.1f} ms/frame, wall {plain.wall_ms:6.1f}")
    print(f"  tracker, trace on:  cpu {traced.cpu_ms:6.1f} ms/frame, wall {traced.wall_ms:6.1f}")
    print(
        f"  {'recording (ms per frame)':<48} {'log cpu':>7} {'wall':>6} {'close':>6} {'fps':>6} "
        f"{'MiB/frame':>10} {'/traced':>8} {'/plain':>7}"
    )
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for variant in VARIANTS:
            samples = [record(Path(folder), run, variant) for _ in range(repeats)]
            logged, closed, mib = best([s[0] for s in samples]), best([s[1] for s in samples]), samples[-1][2]
            fps = 1000.0 / (logged.cpu_ms + closed.cpu_ms)
            results[variant.name] = (logged.cpu_ms / traced.cpu_ms, fps, mib)
            cpu = logged.cpu_ms
            print(
                f"  {variant.name:<48} {cpu:7.1f} {logged.wall_ms:6.1f} {closed.wall_ms:6.1f} {fps:6.1f} "
                f"{mib:10.3f} {cpu / traced.cpu_ms:8.1%} {cpu / plain.cpu_ms:7.1%}"
            )
    light = results[VARIANTS[0].name][0]
    print(f"  aim light < 10% of the traced tracker: {'met' if light < 0.10 else 'NOT met'} ({light:.1%})")
    if height >= 1080:
        _, fps, mib = results[VARIANTS[1].name]
        met = "met" if mib < 1.0 and fps >= 10 else "NOT met"
        print(f"  aim full < 1 MiB/frame and >= 10 frames/s: {met} ({mib:.2f} MiB, {fps:.1f} fps)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--sizes", default="960x540,1920x1080")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"rerun-sdk {rr.__version__}")
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.split("x"))
        bench_size(width, height, args.frames, args.repeats)


if __name__ == "__main__":
    main()
