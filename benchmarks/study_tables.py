"""The README's study tables, each from `grasp-viewer ablate` runs: which shape OCR compares with
(`ocr`), what each geometric cue gives on the same perception (`cues`), and the voxel edge against the
fixed sizes at two resolutions (`voxel-size`). Printed as Markdown; every number is a study's own output
(its --json), averaged over seeds where a scene has several.

Run (slow: tens of minutes; perception is cached, so a second run only tracks):

    python benchmarks/study_tables.py ocr [--seeds 0,1,2] [--shared ../shared]
    python benchmarks/study_tables.py cues
    python benchmarks/study_tables.py voxel-size [--frames N]

Groups: the five synthetic scenes with exact depth (`synthetic`) and with monocular-like relative depth
(`synthetic-mono`, the paper's [0, 255] regime), each over the seeds; TUD-Campus and TUD-Stadtmitte
(public Faster R-CNN detections, box-height depth, GrabCut masks and OSNet ReID; and box masks without
ReID) when ../shared is there; for the voxel size also the scenes exported at 1920x1080, run as MOT
folders with the box-height prior and box masks, and with their exact depth and masks.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

SCENES = ("demo", "crossing", "crowd", "dance", "approach")
GRASP_VIEWER = [sys.executable, "-m", "grasp_viewer"]


@dataclass(frozen=True)
class Group:
    """A column group of a table: one perception on some sequences, each run as one ablate call."""

    name: str
    runs: tuple[tuple[str, ...], ...]
    """Each run: the sequence (and its own flags) given to `ablate`."""
    perception: tuple[str, ...]


def scene_groups(seeds: list[int]) -> list[Group]:
    return [
        Group(
            f"{scene}, {depth}",
            tuple((scene, "--seed", str(seed)) for seed in seeds),
            ("--depth", depth),
        )
        for depth in ("synthetic", "synthetic-mono")
        for scene in SCENES
    ]


def tud_groups(shared: Path) -> list[Group]:
    mot15 = shared / "data" / "mot15"
    reid = shared / "data" / "models" / "reid" / "osnet_x0_25_msmt17.onnx"
    if not mot15.is_dir():
        print(f"(no {mot15}: the TUD columns are left out)", file=sys.stderr)
        return []
    groups = []
    for name in ("TUD-Campus", "TUD-Stadtmitte"):
        folder = mot15 / name
        detections = ("--detections", str(folder / "det" / "det_sort_frcnn.txt"), "--depth", "box-height")
        groups.append(
            Group(
                f"{name}, GrabCut + OSNet",
                ((str(folder),),),
                (*detections, "--masks", "grabcut", "--reid", "onnx", "--reid-model", str(reid)),
            )
        )
        groups.append(
            Group(f"{name}, box masks", ((str(folder),),), (*detections, "--masks", "box", "--no-appearance"))
        )
    return groups


def exported_groups(folder: Path, frames: int | None) -> list[Group]:
    """The scenes at 1920x1080 as MOT folders (exported once into `folder`), with the box-height prior
    and box masks, and with their own exact depth and masks."""
    groups = []
    for scene in SCENES:
        target = folder / scene
        if not target.is_dir():
            export = [*GRASP_VIEWER, "scenarios", "export", scene, str(folder), "--size", "1920x1080"]
            if frames is not None:
                export += ["--frames", str(frames)]
            subprocess.run([*export, "--no-progress"], check=True)
        camera = ("--camera", "ucmc", "--camera-file", str(target / "camera.txt"))
        groups.append(
            Group(
                f"{scene} 1080p, box-height + box masks",
                ((str(target),),),
                (
                    "--detector",
                    "public",
                    "--depth",
                    "box-height",
                    "--masks",
                    "box",
                    "--no-appearance",
                    *camera,
                ),
            )
        )
        groups.append(
            Group(
                f"{scene} 1080p, exact depth + masks",
                ((str(target),),),
                (
                    "--detector",
                    "public",
                    "--depth",
                    "precomputed",
                    "--depth-dir",
                    str(target / "depth"),
                    "--masks",
                    "precomputed",
                    "--masks-dir",
                    str(target / "masks"),
                    "--no-appearance",
                    *camera,
                ),
            )
        )
    return groups


def run_study(study: str, index: int, group: Group, extra: tuple[str, ...], out: Path) -> list[dict]:
    """The study's rows for each run of the group (its --json)."""
    results = []
    for k, run in enumerate(group.runs):
        json_path = out / f"{study}-{index:02d}-{k}.json"
        command = [*GRASP_VIEWER, "ablate", *run, "--study", study, *group.perception, *extra]
        command += ["--out", str(out / f"{study}-{index:02d}-{k}"), "--json", str(json_path), "--no-progress"]
        print("$ grasp-viewer", " ".join(command[3:]), file=sys.stderr, flush=True)
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        results.append(json.loads(json_path.read_text()))
    return results


def combined(row: dict) -> dict:
    return row["metrics"]["COMBINED_SEQ"]


def mean(values: list[float]) -> float:
    return statistics.fmean(values) if values else math.nan


def cell(study_runs: list[dict], row_name: str, what: str) -> float:
    """A row's figure averaged over the group's runs: HOTA / AssA / IDF1 (percent), IDSW and OCR
    matches (summed), the share of overlapping pairs at voxel IoU 1 (percent)."""
    rows = [next(r for r in run["rows"] if r["name"] == row_name) for run in study_runs]
    if what in ("HOTA", "AssA", "IDF1"):
        return mean([100 * combined(r)[what] for r in rows])
    if what == "IDSW":
        return sum(combined(r)["IDSW"] for r in rows)
    if what == "OCR":
        return sum((r["stages"].get("ocr") or {}).get("matches", 0) for r in rows)
    if what == "IoU=1":
        pairs = sum((r["clouds"] or {}).get("pairs", 0) for r in rows)
        ones = sum((r["clouds"] or {}).get("pairs_one", 0) for r in rows)
        return 100 * ones / pairs if pairs else math.nan
    raise ValueError(what)


def markdown(what: str, groups: list[Group], per_group: list[list[dict]]) -> str:
    """One table of one figure: a line per group, a column per study row."""
    row_names = [r["name"] for r in per_group[0][0]["rows"]]
    lines = [f"{what}:", "", "| | " + " | ".join(row_names) + " |", "|---|" + "---|" * len(row_names)]
    for group, runs in zip(groups, per_group, strict=True):
        values = [cell(runs, name, what) for name in row_names]
        shown = [
            "–" if math.isnan(v) else f"{v:.0f}" if what in ("IDSW", "OCR") else f"{v:.1f}" for v in values
        ]
        lines.append(f"| {group.name} | " + " | ".join(shown) + " |")
    return "\n".join(lines) + "\n"


def footprint_gaps(groups: list[Group], sizes: list[list[dict]], footprints: list[list[dict]]) -> str:
    """Each footprint's HOTA minus the best fixed edge's, per group, with the mean and the worst case."""
    names = [r["name"] for r in footprints[0][0]["rows"]]
    lines = [
        "Footprint minus the best fixed edge (HOTA):",
        "",
        "| | " + " | ".join(f"{name} px" for name in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    gaps: dict[str, list[float]] = {name: [] for name in names}
    for group, size_runs, footprint_runs in zip(groups, sizes, footprints, strict=True):
        fixed = [r["name"] for r in size_runs[0]["rows"] if r["name"] != "default"]
        best = max(cell(size_runs, name, "HOTA") for name in fixed)
        row = [cell(footprint_runs, name, "HOTA") - best for name in names]
        for name, gap in zip(names, row, strict=True):
            gaps[name].append(gap)
        lines.append(f"| {group.name} | " + " | ".join(f"{gap:+.1f}" for gap in row) + " |")
    lines.append("| mean | " + " | ".join(f"{mean(gaps[name]):+.2f}" for name in names) + " |")
    lines.append("| worst | " + " | ".join(f"{min(gaps[name]):+.1f}" for name in names) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("table", choices=("ocr", "cues", "voxel-size"))
    parser.add_argument("--seeds", default="0,1,2", help="scene seeds (default 0,1,2)")
    parser.add_argument("--shared", type=Path, default=Path("../shared"), help="the shared data folder")
    parser.add_argument("--frames", type=int, default=None, help="frames per sequence (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="keep the studies' files here")
    parser.add_argument("--exports", type=Path, default=None, help="where the 1080p exports go (kept)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    extra = ("--frames", str(args.frames)) if args.frames else ()
    out = args.out or Path(tempfile.mkdtemp(prefix="study-tables-"))
    out.mkdir(parents=True, exist_ok=True)
    if args.table == "voxel-size":
        exports = args.exports or out / "exports"
        exports.mkdir(parents=True, exist_ok=True)
        groups = tud_groups(args.shared) + exported_groups(exports, args.frames)
        studies, columns = ("voxel-size", "voxel-footprint"), ("HOTA", "IDSW", "IoU=1")
    else:
        groups = scene_groups(seeds) + tud_groups(args.shared)
        studies = ("ocr-cloud",) if args.table == "ocr" else ("cues",)
        columns = ("HOTA", "IDSW", "OCR") if args.table == "ocr" else ("HOTA", "AssA", "IDF1", "IDSW")
    results = {}
    for study in studies:
        per_group = [run_study(study, k, group, extra, out) for k, group in enumerate(groups)]
        results[study] = per_group
        print(
            f"`ablate --study {study}`; scenes over seeds {args.seeds} "
            "(HOTA, AssA, IDF1 averaged; IDSW, OCR summed)\n",
            flush=True,
        )
        for what in columns:
            print(markdown(what, groups, per_group), flush=True)
    if args.table == "voxel-size":
        print(footprint_gaps(groups, results["voxel-size"], results["voxel-footprint"]), flush=True)


if __name__ == "__main__":
    main()
