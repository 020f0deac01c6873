"""Perception speed on TUD-Stadtmitte (640x480), printed (not asserted): YOLOX-nano ms/frame, OSNet x0.25
ReID ms/crop, GrabCut ms/box, and the box-height prior ms/frame. ReID and GrabCut run on the perception
worker pool (one thread per usable core) and again on one worker in the same process: the ratio is the
pool's speed-up (the masks and embeddings are the same, see the tests).

    python benchmarks/bench_perception.py [--shared ../shared] [--frames 20]

Images are decoded before timing (the cost of reading JPEGs is the sequence's, not the provider's). ReID
and GrabCut run on the ground-truth boxes of the same frames, so the per-crop and per-box figures do not
depend on what the detector found. Each figure is the median over frames.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from tracker.io.mot import read_ground_truth
from tracker.io.mot_sequence import MotSequence
from tracker.io.sequence import FrameContext
from tracker.perception.depth_priors import BoxHeightDepth
from tracker.perception.grabcut import GrabCutSegmenter
from tracker.perception.intrinsics import FovCamera
from tracker.perception.onnx_models import cpu_threads
from tracker.perception.reid import OnnxReidEmbedder
from tracker.perception.workers import worker_count
from tracker.perception.yolox import YoloxDetector


def gt_boxes_by_frame(sequence: MotSequence) -> dict[int, np.ndarray]:
    gt = read_ground_truth(sequence.folder / "gt" / "gt.txt")
    boxes = gt.boxes.copy()
    boxes[:, 2:] += boxes[:, :2]
    return {int(f): boxes[gt.frames == f] for f in np.unique(gt.frames)}


def timed_ms(call) -> float:
    started = time.perf_counter()
    call()
    return (time.perf_counter() - started) * 1000.0


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    data = args.shared / "data"
    sequence_dir = data / "mot15" / "TUD-Stadtmitte"
    yolox_path = data / "models" / "detector" / "yolox_nano_416x416.onnx"
    reid_path = data / "models" / "reid" / "osnet_x0_25_msmt17.onnx"
    for needed in (sequence_dir, yolox_path, reid_path):
        if not needed.exists():
            print(f"needs {needed}", file=sys.stderr)
            return 1

    sequence = MotSequence(sequence_dir)
    boxes = gt_boxes_by_frame(sequence)
    indices = list(range(1, sequence.info.length + 1, max(1, sequence.info.length // args.frames)))
    frames = [FrameContext(sequence, i, sequence.image(i)) for i in indices[: args.frames]]
    detector = YoloxDetector(yolox_path)
    embedder = OnnxReidEmbedder(reid_path)
    segmenter = GrabCutSegmenter()
    one_embedder = OnnxReidEmbedder(reid_path, workers=1)
    one_segmenter = GrabCutSegmenter(workers=1)
    prior = BoxHeightDepth(FovCamera())
    detector.detect(frames[0])  # first runs allocate onnxruntime's buffers
    embedder.embed(frames[0], boxes[frames[0].index][:1])

    yolox_ms, prior_ms, detections = [], [], []
    reid_ms, grabcut_ms, one_reid_ms, one_grabcut_ms = [], [], [], []
    for frame in frames:
        yolox_ms.append(timed_ms(lambda f=frame: detections.append(detector.detect(f))))
        truth = boxes.get(frame.index, np.empty((0, 4)))
        if len(truth):
            reid_ms.append(timed_ms(lambda f=frame, b=truth: embedder.embed(f, b)) / len(truth))
            one_reid_ms.append(timed_ms(lambda f=frame, b=truth: one_embedder.embed(f, b)) / len(truth))
            grabcut_ms.append(timed_ms(lambda f=frame, b=truth: segmenter.segment(f, b)) / len(truth))
            one_grabcut_ms.append(timed_ms(lambda f=frame, b=truth: one_segmenter.segment(f, b)) / len(truth))
        prior_ms.append(timed_ms(lambda f=frame: prior.estimate(f, detections[-1])))

    people = sum(len(boxes.get(f.index, ())) for f in frames)
    workers = worker_count()
    print(f"TUD-Stadtmitte 640x480, {len(frames)} frames, {people} GT boxes, {cpu_threads()} CPU threads")
    print(f"  YOLOX-nano 416x416      {statistics.median(yolox_ms):7.1f} ms/frame")
    for name, pooled, one, note in (
        ("OSNet x0.25 ReID", reid_ms, one_reid_ms, "ms/crop (batch-1 graph: a run per crop)"),
        ("GrabCut (3 iterations)", grabcut_ms, one_grabcut_ms, "ms/box (crops downscaled to 128 px)"),
    ):
        pool, single = statistics.median(pooled), statistics.median(one)
        print(
            f"  {name:22s}  {pool:7.1f} {note}, {workers} workers; one worker {single:7.1f} "
            f"({single / pool:.2f}x)"
        )
    print(f"  box-height depth prior  {statistics.median(prior_ms):7.2f} ms/frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
