"""Recordings at 1080p (printed, not asserted): MiB per frame on disk and uncompressed, and the viewer's time
and peak memory to open them, for the default recording of `run` and the side-by-side recording of
`diff`, against a baseline tree (the recordings as they were: rerun-sdk 0.41, `--record full`) run in
the same call.

    python benchmarks/bench_record_density.py --baseline-python /path/to/old/.venv/bin/python \
        --baseline-tree /path/to/old/checkout [--people 10,150] [--frames 525,60] [--no-viewer] [--keep DIR]

Scenes: the crowd plaza seen by a 1920 x 1080 camera (bench_tracker.plaza_1080p) with 10 people (the
issue's 10-20 people of a MOT15 1080p sequence, 525 frames like ADL-Rundle-6) and with 150 (MOT20
density), each exported once as a MOTChallenge folder and tracked as the issue measured MOT15: public
detections, box-height depth, box masks (every box pixel goes into a cloud: the largest clouds), no
ReID. Each command runs in a process of its own on perception cached beforehand; the baseline tree runs
the same commands with its own interpreter (PYTHONPATH=the tree) and its own defaults then.

Per recording: MiB per frame on disk (file size / frames), uncompressed (`rerun rrd stats`' chunk bytes
uncompressed, the recording's store, not the blueprint), the uncompressed total for the frames, and
`grasp-viewer view REC --frame LAST --screenshot` (headless native viewer; needs a Vulkan driver, e.g.
Mesa's lavapipe; --no-viewer leaves it out): its seconds and the peak resident memory of it and its
viewer. Aims (issue 24): at 1080p, 525 frames and 10-20 people, the default `run` recording and the
`diff` side-by-side under 1.5 MiB/frame on disk and 4 GiB uncompressed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from bench_diff_scale import export
from processes import Measured, measured

NOW = Path(__file__).resolve().parents[1]
RERUN = Path(sys.executable).with_name("rerun")
AIM_DISK_MIB = 1.5
AIM_UNCOMPRESSED_GIB = 4.0
_UNCOMPRESSED = re.compile(r"chunk_byte_size_uncompressed_total = ([\d. ]+) (B|KiB|MiB|GiB)")
_STORE = re.compile(r"^Chunk index for StoreId\((\w+),")
_UNITS = {"B": 1, "KiB": 2**10, "MiB": 2**20, "GiB": 2**30}


@dataclass(frozen=True)
class Tree:
    """Where a grasp-viewer comes from: an interpreter and the checkout it imports."""

    name: str
    python: Path
    path: Path

    def command(self, *arguments: str) -> list[str]:
        # -P: the working directory (perhaps the other tree) does not go before PYTHONPATH.
        return [str(self.python), "-P", "-m", "grasp_viewer", *arguments]

    def environment(self, cache: Path) -> dict[str, str]:
        return {"PYTHONPATH": str(self.path), "GRASP_CACHE_DIR": str(cache)}


@dataclass(frozen=True)
class Figures:
    disk_mib: float
    uncompressed_mib: float
    total_gib: float
    viewer: Measured | None


def uncompressed_bytes(recording: Path) -> float:
    """The recording store's uncompressed chunk bytes, as `rerun rrd stats` counts them."""
    stats = subprocess.run(
        [str(RERUN), "rrd", "stats", str(recording)], capture_output=True, text=True, check=True
    ).stdout
    total, store = 0.0, ""
    for line in stats.splitlines():
        found = _STORE.match(line)
        if found:
            store = found.group(1)
        size = _UNCOMPRESSED.search(line)
        if size and store == "Recording":
            total += float(size.group(1).replace(" ", "")) * _UNITS[size.group(2)]
    return total


def figures(tree: Tree, recording: Path, frames: int, cache: Path, viewer: bool) -> Figures:
    uncompressed = uncompressed_bytes(recording)
    opened = None
    if viewer:
        picture = recording.with_suffix(".png")
        command = tree.command("view", str(recording), "--frame", str(frames), "--screenshot", str(picture))
        log = recording.with_suffix(".view.log")
        opened = measured(command, log, env=tree.environment(cache), what=f"view {recording.name}")
    return Figures(
        disk_mib=recording.stat().st_size / 2**20 / frames,
        uncompressed_mib=uncompressed / 2**20 / frames,
        total_gib=uncompressed / 2**30,
        viewer=opened,
    )


def recorded(tree: Tree, command: str, arguments: list[str], out: Path, cache: Path) -> Path:
    """`grasp-viewer COMMAND ARGUMENTS --out OUT` by the tree; the recording it wrote."""
    out.mkdir(parents=True, exist_ok=True)
    run = [*tree.command(command, *arguments), "--out", str(out), "--no-progress"]
    measured(run, out / f"{command}.log", env=tree.environment(cache), what=f"{tree.name} {command}")
    pattern = "*__diff.rrd" if command == "diff" else "*__*.rrd"
    found = sorted(out.glob(pattern))
    if not found:
        raise SystemExit(f"{tree.name} {command} wrote no recording in {out}")
    return found[0]


def line(label: str, now: Figures, base: Figures | None) -> str:
    def ratio(a: float, b: float | None) -> str:
        return f" ({a / b:4.2f}x)" if b else ""

    disk = ratio(now.disk_mib, base and base.disk_mib)
    whole = ratio(now.uncompressed_mib, base and base.uncompressed_mib)
    text = (
        f"  {label:<26} {now.disk_mib:7.3f} MiB/frame on disk{disk}, "
        f"{now.uncompressed_mib:7.3f} uncompressed{whole} = {now.total_gib:5.2f} GiB"
    )
    if now.viewer is not None:
        viewer_base = base.viewer if base is not None else None
        text += (
            f"; viewer {now.viewer.wall_s:5.1f} s, peak {now.viewer.peak_mib:6.0f} MiB"
            f"{ratio(now.viewer.peak_mib, viewer_base and viewer_base.peak_mib)}"
        )
    return text


def bench_scene(people: int, frames: int, trees: tuple[Tree, Tree | None], out: Path, viewer: bool) -> None:
    now, base = trees
    folder = out / f"plaza-{people}-{frames}"
    started = time.perf_counter()
    sequence = folder / "export" / "plaza-1080p"
    if not sequence.is_dir():
        export(folder / "export", people, frames)
    took = time.perf_counter() - started
    print(f"\nthe plaza at 1920x1080, {people} people, {frames} frames (exported in {took:.0f} s)")
    perception = ["--detector", "public", "--depth", "box-height", "--masks", "box", "--reid", "none"]
    arguments = [str(sequence), "--frames", str(frames), *perception]
    for tree in (t for t in trees if t is not None):
        # The perception cached once per tree, untimed (their caches need not share a format).
        warm = [*tree.command("run", *arguments, "--record", "off", "--no-progress")]
        warm += ["--out", str(folder / f"warm-{tree.name}")]
        cache = folder / f"cache-{tree.name}"
        measured(warm, folder / f"warm-{tree.name}.log", env=tree.environment(cache), what="warm-up")
    rows: list[tuple[str, Figures, Figures | None]] = []
    for command, modes in (("run", ("compact", "full")), ("diff", ("compact",))):
        base_figures = None
        if base is not None:
            cache = folder / f"cache-{base.name}"
            path = recorded(base, command, arguments, folder / f"{command}-{base.name}", cache)
            base_figures = figures(base, path, frames, cache, viewer)
            rows.append((f"{command} ({base.name}, full)", base_figures, None))
        for mode in modes:
            cache = folder / f"cache-{now.name}"
            path = recorded(now, command, [*arguments, "--record", mode], folder / f"{command}-{mode}", cache)
            rows.append((f"{command} (now, {mode})", figures(now, path, frames, cache, viewer), base_figures))
    for label, got, against in rows:
        print(line(label, got, against))
    for report in sorted(folder.glob("diff-*/*__diff.html")):
        # Issue 23's aim for the HTML report beside it: under 15 MB at 525 frames and 1080p.
        print(f"  report of {report.parent.name}: {report.stat().st_size / 1e6:.1f} MB")
    for label, got, _ in rows:
        # Issue 24's aim is for 10-20 people (a MOT15 1080p sequence); denser scenes are shown, not judged.
        if label.endswith("(now, compact)") and people <= 20:
            at_525 = got.total_gib * 525 / frames
            met = got.disk_mib < AIM_DISK_MIB and at_525 < AIM_UNCOMPRESSED_GIB
            aim = f"< {AIM_DISK_MIB} MiB/frame on disk, < {AIM_UNCOMPRESSED_GIB} GiB uncompressed"
            verdict = "met" if met else "NOT met"
            print(f"    aim {label.split()[0]}: {aim} for 525 frames ({at_525:.2f} GiB): {verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--people", default="10,150", help="people on each plaza (default 10,150)")
    parser.add_argument("--frames", default="525,60", help="frames of each plaza (default 525,60)")
    parser.add_argument("--baseline-python", type=Path, help="the baseline tree's interpreter")
    parser.add_argument("--baseline-tree", type=Path, help="the baseline checkout (imported via PYTHONPATH)")
    parser.add_argument("--no-viewer", action="store_true", help="leave out opening the recordings")
    parser.add_argument("--keep", type=Path, help="export, run and record in this folder (kept, reused)")
    args = parser.parse_args()
    now = Tree("now", Path(sys.executable), NOW)
    base = None
    if args.baseline_python is not None and args.baseline_tree is not None:
        base = Tree("baseline", args.baseline_python, args.baseline_tree.resolve())
    people = [int(p) for p in args.people.split(",")]
    frames = [int(f) for f in args.frames.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-density-") as scratch:
        out = args.keep or Path(scratch)
        for count, length in zip(people, frames, strict=True):
            bench_scene(count, length, (now, base), out, not args.no_viewer)


if __name__ == "__main__":
    main()
