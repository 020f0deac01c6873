"""Tracker speed, printed (not asserted): frames/s of `ocsort` and `grasptrack`, ms per voxel IoU matrix.

    python benchmarks/bench_tracker.py [--shared ../shared] [--repeats 5]

Baselines run in the same process, and every figure is also given as a ratio to its baseline:
- `ocsort` on TUD-Campus / TUD-Stadtmitte (Faster R-CNN detections), the best of N runs; the reference
  OC-SORT measured about 780 frames/s on TUD-Campus on this kind of machine (shared reference README);
- `grasptrack` on TUD-Stadtmitte detections with synthetic depth and masks (each box an ellipse at the
  depth its height implies), so the tracker back-projects clouds and runs voxel IoU in every stage;
  ratio against `ocsort` on the same detections;
- the voxel IoU matrix of 50 x 50 clouds of 2,000 points, pair grid and global grid, against Python
  sets of voxel tuples (the definition written out).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from tracker.config import GRASPTRACK, OCSORT, TrackerConfig
from tracker.frame import FrameInputs, InstanceMask
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.io.mot import read_detections, read_seqinfo
from tracker.voxels import voxel_iou_matrix

PERSON_HEIGHT_M = 1.7
REFERENCE_OCSORT_FPS = 780.0
"""The reference OC-SORT's update-loop speed on TUD-Campus on this kind of machine (shared README)."""


def best_fps(config: TrackerConfig, frames: list[FrameInputs], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        tracker = GraspTracker(config)
        started = time.perf_counter()
        for inputs in frames:
            tracker.update(inputs)
        best = min(best, time.perf_counter() - started)
    return len(frames) / best


def ellipse_mask(box: np.ndarray, shape: tuple[int, int]) -> InstanceMask:
    """The ellipse inscribed in a box (clipped to the image): a person-shaped stand-in for a segmenter."""
    x0, y0 = max(int(box[0]), 0), max(int(box[1]), 0)
    x1, y1 = min(int(np.ceil(box[2])), shape[1]), min(int(np.ceil(box[3])), shape[0])
    rows, cols = np.ogrid[y0:y1, x0:x1]
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    ax, ay = max((box[2] - box[0]) / 2, 1), max((box[3] - box[1]) / 2, 1)
    inside = ((cols + 0.5 - cx) / ax) ** 2 + ((rows + 0.5 - cy) / ay) ** 2 <= 1.0
    return InstanceMask(x0, y0, inside.reshape(max(y1 - y0, 0), max(x1 - x0, 0)))


def synthetic_perception(boxes: np.ndarray, camera: Camera, shape: tuple[int, int]):
    """A depth map with each box's ellipse at the depth its height implies, farther first (z-buffer)."""
    depth = np.full(shape, 30.0, np.float32)
    distances = camera.fy * PERSON_HEIGHT_M / np.maximum(boxes[:, 3] - boxes[:, 1], 1.0)
    masks = [ellipse_mask(box, shape) for box in boxes]
    for index in np.argsort(-distances):
        depth[masks[index].to_full(shape)] = distances[index]
    return depth, masks


def grasptrack_frames(sequence: Path) -> list[FrameInputs]:
    info = read_seqinfo(sequence / "seqinfo.ini")
    dets = read_detections(sequence / "det" / "det_sort_frcnn.txt")
    camera = Camera.from_fov(info.width, info.height, 60.0)
    frames = []
    for index in range(1, info.length + 1):
        boxes = dets.frame(index)
        depth, masks = synthetic_perception(boxes, camera, (info.height, info.width))

        def segment(prompts: np.ndarray, shape=(info.height, info.width)) -> list[InstanceMask]:
            return [ellipse_mask(p, shape) for p in prompts]

        frames.append(FrameInputs(boxes, depth, "m", masks, None, camera, segment))
    return frames


def person_cloud(rng: np.random.Generator, points: int) -> np.ndarray:
    centre = np.array([rng.uniform(-4, 4), rng.uniform(-1, 1), rng.uniform(3, 15)])
    offsets = np.stack(
        [rng.uniform(-0.25, 0.25, points), rng.uniform(-0.85, 0.85, points), rng.normal(0, 0.1, points)],
        axis=1,
    )
    return (centre + offsets).astype(np.float32)


def python_sets_iou(a: list[np.ndarray], b: list[np.ndarray], size: float) -> np.ndarray:
    out = np.zeros((len(a), len(b)))
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            origin = np.minimum(x.min(axis=0), y.min(axis=0))
            vx = set(map(tuple, np.floor((x - origin) / size).astype(int).tolist()))
            vy = set(map(tuple, np.floor((y - origin) / size).astype(int).tolist()))
            out[i, j] = len(vx & vy) / len(vx | vy)
    return out


def timed_ms(function, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    mot15 = args.shared / "data" / "mot15"
    if not mot15.is_dir():
        sys.exit(f"needs the MOT15 sequences in {mot15}")

    print("ocsort (detections only), best of", args.repeats)
    ocsort_fps = {}
    for name in ("TUD-Campus", "TUD-Stadtmitte"):
        sequence = mot15 / name
        info = read_seqinfo(sequence / "seqinfo.ini")
        dets = read_detections(sequence / "det" / "det_sort_frcnn.txt")
        frames = [FrameInputs(dets.frame(i)) for i in range(1, info.length + 1)]
        ocsort_fps[name] = best_fps(OCSORT, frames, args.repeats)
        ratio = ocsort_fps[name] / REFERENCE_OCSORT_FPS
        print(f"  {name:15s} {ocsort_fps[name]:7.0f} frames/s  ({ratio:.2f}x the reference's ~780)")

    print("grasptrack on TUD-Stadtmitte detections with synthetic depth and masks (clouds built per frame)")
    frames = grasptrack_frames(mot15 / "TUD-Stadtmitte")
    for label, config in (
        ("paper defaults (no ReID)", GRASPTRACK),
        ("2D IoU association", GRASPTRACK.replace(association="iou2d")),
        ("track clouds = last observed", GRASPTRACK.replace(track_cloud="last_observed")),
        ("global voxel grid", GRASPTRACK.replace(voxel_grid="global")),
        ("clouds on every 4th row and column", GRASPTRACK.replace(cloud_stride=4)),
    ):
        fps = best_fps(config, frames, max(1, args.repeats // 2))
        print(f"  {label:30s} {fps:7.0f} frames/s  ({fps / ocsort_fps['TUD-Stadtmitte']:.2f}x ocsort)")

    print("voxel IoU matrix, 50 x 50 person-like clouds of 2,000 points, voxel 0.4 m")
    rng = np.random.default_rng(0)
    dets = [person_cloud(rng, 2000) for _ in range(50)]
    tracks = [c + rng.normal(0, 0.05, 3).astype(np.float32) for c in dets]
    for name, local in (("realistic scene (few overlapping pairs)", False), ("every pair overlapping", True)):
        a = [c - c.mean(axis=0) if local else c for c in dets]
        b = [c - c.mean(axis=0) + rng.normal(0, 0.05, 3).astype(np.float32) if local else c for c in tracks]
        baseline = timed_ms(lambda a=a, b=b: python_sets_iou(a, b, 0.4), 1)
        pair = timed_ms(lambda a=a, b=b: voxel_iou_matrix(a, b, 0.4, "pair"), args.repeats)
        global_ = timed_ms(lambda a=a, b=b: voxel_iou_matrix(a, b, 0.4, "global"), args.repeats)
        print(
            f"  {name}: pair grid {pair:6.1f} ms, global grid {global_:6.1f} ms, "
            f"python sets {baseline:7.1f} ms ({baseline / pair:.0f}x / {baseline / global_:.0f}x slower)"
        )


if __name__ == "__main__":
    main()
