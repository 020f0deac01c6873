"""Tracker speed, printed (not asserted): frames/s of `ocsort` and `grasptrack`, ms per voxel IoU matrix.

    python benchmarks/bench_tracker.py [--shared ../shared] [--repeats 5]

Baselines run in the same process, and every figure is also given as a ratio to its baseline:
- `ocsort` on TUD-Campus / TUD-Stadtmitte (Faster R-CNN detections), the best of N runs; the reference
  OC-SORT measured about 780 frames/s on TUD-Campus on this kind of machine (shared reference README);
- `grasptrack` on TUD-Stadtmitte detections with synthetic depth and masks (each box an ellipse at the
  depth its height implies), so the tracker back-projects clouds and runs voxel IoU in every stage;
  ratio against `ocsort` on the same detections;
- the voxel IoU matrix of 50 x 50 clouds of 2,000 points, pair grid and global grid, against Python
  sets of voxel tuples (the definition written out);
- the voxel IoU matrix of full-resolution person clouds (every mask pixel) in a realistic scene: the
  `crowd` plaza rendered at 1920 x 1080 with 50 and with 150 people (MOT20 density), detections' clouds
  on one frame against the same people two frames later, at 0.2 m (the metric default) and 0.4 m;
  against Python sets of voxel tuples over the candidate pairs (all others are 0 by their bounds);
- the tracker on the `demo` and `crowd` scenarios (exact synthetic perception, clouds from every mask
  pixel, perception computed beforehand): frames/s, against the same tracker with 2D IoU association
  (no clouds) in the same process.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tracker.clouds import CloudSet, measure_objects
from tracker.config import GRASPTRACK, OCSORT, TrackerConfig
from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.io.mot import read_detections, read_seqinfo
from tracker.io.sequence import FrameContext
from tracker.io.sources import open_sequences
from tracker.io.synthetic.paths import frame_times, make_walker, polyline_walk
from tracker.io.synthetic.render import Renderer
from tracker.io.synthetic.scenarios import FRAME_RATE, PLAZA_RIG, random_look
from tracker.io.synthetic.scene import Scene
from tracker.masks import InstanceMask
from tracker.perception.synthetic import SyntheticPerception
from tracker.voxels import candidate_pairs, voxel_iou_matrix

PERSON_HEIGHT_M = 1.7
REFERENCE_OCSORT_FPS = 780.0
"""The reference OC-SORT's update-loop speed on TUD-Campus on this kind of machine (shared README)."""


def best_fps(config: TrackerConfig, frames: list[FrameInputs], repeats: int) -> float:
    """Frames/s of the best of `repeats` runs, after one untimed run that answers (and memoises) the
    tracker's box prompts, as `run` takes them from the perception cache: the tracker alone is timed."""
    best = float("inf")
    for repeat in range(repeats + 1):
        tracker = GraspTracker(config)
        started = time.perf_counter()
        for inputs in frames:
            tracker.update(inputs)
        if repeat:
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

        shape = (info.height, info.width)
        segment = memoised(lambda prompts, shape=shape: [ellipse_mask(p, shape) for p in prompts])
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


def plaza_1080p(people: int, frames: int = 3) -> Scene:
    """The `crowd` scenario's plaza (its layout rule) seen by a 1920 x 1080 camera of the same view; each
    person walks back and forth along one line, as often as it takes to stay on it for `frames`."""
    rng = np.random.default_rng(103)
    rig = dataclasses.replace(PLAZA_RIG, width=1920, height=1080, focal_px=2 * PLAZA_RIG.focal_px)
    times = frame_times(frames, FRAME_RATE)
    walkers = []
    for i in range(people):
        forward = float(rng.uniform(6.0, 26.0))
        start = np.array([rng.uniform(-0.55 * forward, 0.55 * forward), forward])
        angle = float(rng.uniform(-math.pi, math.pi))
        direction = np.array([math.cos(angle), 0.5 * math.sin(angle)])
        speed = float(rng.uniform(0.8, 1.7))
        legs = max(1, math.ceil(speed * times[-1] / (10.0 * np.linalg.norm(direction))))
        if legs > 1 and forward + 10.0 * direction[1] < 5.0:
            direction[1] = -direction[1]  # walking back and forth towards the camera would reach its lens
        corners = np.array([start + 10.0 * direction * (leg % 2) for leg in range(legs + 1)])
        walkers.append(make_walker(i + 1, random_look(rng, i), polyline_walk(corners, speed, times)))
    return Scene("plaza-1080p", rig, tuple(walkers), FRAME_RATE, frames)


def full_resolution_clouds(people: int) -> tuple[CloudSet, CloudSet]:
    """Every visible pixel of each person back-projected, on frame 1 and on frame 3."""
    scene = plaza_1080p(people)
    renderer = Renderer(scene, 0)

    def clouds(index: int) -> CloudSet:
        frame = renderer.render(index, shade=False)
        masks = [frame.mask(int(i)) for i in frame.annotations.ids]
        boxes = frame.annotations.boxes
        measured = measure_objects(frame.depth, "m", scene.rig.camera, boxes, masks, build_clouds=True)
        cloud_set = measured.clouds
        assert cloud_set is not None
        return cloud_set

    return clouds(1), clouds(3)


def python_sets_candidates(a: CloudSet, b: CloudSet, size: float) -> np.ndarray:
    """The definition written out, over the pairs whose bounds can overlap (all others are 0)."""
    ia, ib = candidate_pairs(a, b, size)
    out = np.zeros((len(a), len(b)))
    for i, j in zip(ia, ib, strict=True):
        out[i, j] = python_sets_iou([a.cloud(i)], [b.cloud(j)], size)[0, 0]
    return out


def memoised(
    segment: Callable[[np.ndarray], list[InstanceMask]],
) -> Callable[[np.ndarray], list[InstanceMask]]:
    """A frame's box-prompted segmenter that answers each box once (the perception cache's role in `run`)."""
    answers: dict[tuple[float, ...], InstanceMask] = {}

    def answer(boxes: np.ndarray) -> list[InstanceMask]:
        missing = [b for b in boxes if tuple(b) not in answers]
        if missing:
            for box, mask in zip(missing, segment(np.array(missing)), strict=True):
                answers[tuple(box)] = mask
        return [answers[tuple(b)] for b in boxes]

    return answer


def scenario_inputs(name: str) -> list[FrameInputs]:
    """A scenario's frames as the tracker gets them from `run` (exact synthetic perception), with the box
    prompts answered beforehand: the tracker's time alone is timed."""
    (sequence,) = open_sequences(name)
    providers = SyntheticPerception.for_sequence(sequence)
    camera = providers.camera.camera(sequence.info)
    frames = []
    for index in range(1, sequence.info.length + 1):
        context = FrameContext(sequence, index)
        detections = providers.detector.detect(context)
        segment = memoised(lambda boxes, context=context: providers.segmenter.segment(context, boxes))
        frames.append(
            FrameInputs(
                detections,
                providers.depth.estimate(context, detections),
                "m",
                providers.segmenter.segment(context, detections[:, :4]),
                providers.embedder.embed(context, detections[:, :4]),
                camera,
                segment,
            )
        )
    return frames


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

    print("tracker on scenarios, clouds from every mask pixel (perception computed beforehand)")
    for name in ("demo", "crowd"):
        frames = scenario_inputs(name)
        voxel = best_fps(GRASPTRACK, frames, max(1, args.repeats // 2))
        boxes_only = best_fps(GRASPTRACK.replace(association="iou2d"), frames, max(1, args.repeats // 2))
        print(
            f"  {name:6s} grasptrack {voxel:6.0f} frames/s, with 2D IoU association {boxes_only:6.0f} "
            f"({voxel / boxes_only:.2f}x)"
        )

    print("voxel IoU matrix, full-resolution person clouds of the crowd plaza at 1920x1080")
    for people in (50, 150):
        dets, tracks = full_resolution_clouds(people)
        points = int(np.median(np.concatenate([dets.sizes, tracks.sizes])))
        for size in (0.2, 0.4):
            pairs = candidate_pairs(dets, tracks, size)[0].size
            baseline = timed_ms(lambda d=dets, t=tracks, s=size: python_sets_candidates(d, t, s), 1)
            pair = timed_ms(lambda d=dets, t=tracks, s=size: voxel_iou_matrix(d, t, s, "pair"), args.repeats)
            global_ = timed_ms(
                lambda d=dets, t=tracks, s=size: voxel_iou_matrix(d, t, s, "global"), args.repeats
            )
            print(
                f"  {len(dets)} x {len(tracks)} ({points} points median, {pairs} candidate pairs), "
                f"voxel {size} m: "
                f"pair grid {pair:6.1f} ms, global grid {global_:6.1f} ms, python sets {baseline:7.0f} ms "
                f"({baseline / pair:.0f}x / {baseline / global_:.0f}x slower)"
            )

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
