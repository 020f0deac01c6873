"""Timings of the torch adapters on random weights of the real architectures (printed, not asserted), on
the CPU or a GPU (`--device cuda`), at a MOT17-sized 1920 x 1080 frame.

- Depth Anything V2 ViT-B (the paper's; `--depth-size small` for ViT-S) at the default 518 px (network
  input 518 x 924): ms per frame, preprocessing and resize back included.
- EfficientTAM ViT-S at 1024 px (and its 512 px variant): image-encoder ms per frame (a new frame each
  time), then on that cached frame the decoder and the mask upsampling for a frame's box prompts
  (`--boxes` detections and as many track predictions, two calls as the tracker makes them).
- End to end: frames/s of depth + detection masks + the tracker (GRASPTrack, voxel IoU, prompting the
  segmenter with its predicted boxes) over `--frames` new frames.

Each figure is given at `--precision` (auto: float16 autocast on CUDA, float32 on the CPU) and as a ratio
against float32 on the same device, run in the same process. Every model is saved to a temporary folder
in its release format and loaded through the public constructor, the path real weights take. Weights are
random, so the timings hold and the outputs mean nothing. Run:
    python benchmarks/bench_neural.py [--device cuda] [--repeats 3] [--threads N] [--boxes 16] [--skip-real]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from tracker.config import GRASPTRACK
from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.io.sequence import FrameContext
from tracker.perception import depth_anything, efficienttam
from tracker.perception.torch_runtime import import_torch

FRAME_SHAPE = (1080, 1920)
DEPTH_LAYOUTS = {
    # name: (width, layers, heads, neck sizes, fusion size), as the released configs
    "small": (384, 12, 6, [48, 96, 192, 384], 64),
    "base": (768, 12, 12, [96, 192, 384, 768], 128),
}


@dataclass(frozen=True)
class Timing:
    """Median wall and process-CPU milliseconds of one call. CPU time (all threads together) is the
    steadier number on a machine that other processes share; wall time is what a user waits."""

    wall_ms: float
    cpu_ms: float

    def per(self, count: int) -> Timing:
        return Timing(self.wall_ms / count, self.cpu_ms / count)

    def __str__(self) -> str:
        return f"{self.wall_ms:8.1f} ms wall ({self.cpu_ms:8.1f} ms CPU)"


def synchronise() -> None:
    """Wait for queued GPU work, so that a timer reads the work's end, not its launch."""
    torch = import_torch()
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        torch.cuda.synchronize()


def median_timing(run: Callable[[int], object], repeats: int) -> Timing:
    """Timing of run(i) for i = 1..repeats, after one untimed warm-up run(0)."""
    run(0)
    synchronise()
    walls, cpus = [], []
    for i in range(1, repeats + 1):
        wall, cpu = time.perf_counter(), time.process_time()
        run(i)
        synchronise()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return Timing(1000.0 * statistics.median(walls), 1000.0 * statistics.median(cpus))


def ratio(baseline: Timing, timing: Timing) -> str:
    return f"{baseline.wall_ms / timing.wall_ms:5.2f}x float32's speed" if timing.wall_ms > 0 else ""


def parameters(model: object) -> float:
    return sum(p.numel() for p in model.parameters()) / 1e6  # type: ignore[attr-defined]


def frame(seed: int) -> FrameContext:
    image = np.random.default_rng(seed).integers(0, 256, (*FRAME_SHAPE, 3), dtype=np.uint8)
    return FrameContext(sequence=SimpleNamespace(image=lambda _: image), index=seed)  # type: ignore[arg-type]


def person_boxes(count: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    corner = rng.uniform([0, 0], [FRAME_SHAPE[1] - 200, FRAME_SHAPE[0] - 400], (count, 2))
    return np.hstack([corner, corner + rng.uniform([40, 100], [200, 400], (count, 2))])


def depth_anything_model(layout: str) -> object:
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config
    from transformers.utils import logging

    logging.disable_progress_bar()  # save_pretrained's bar would break up the table

    tiny = layout == "tiny"
    width, layers, heads, neck, fusion = (32, 4, 2, [8, 16, 32, 64], 16) if tiny else DEPTH_LAYOUTS[layout]
    backbone = Dinov2Config(
        hidden_size=width,
        num_hidden_layers=layers,
        num_attention_heads=heads,
        image_size=518,
        patch_size=14,
        out_indices=[1, 2, 3, 4] if tiny else [3, 6, 9, 12],
        apply_layernorm=True,
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=width,
        patch_size=14,
        neck_hidden_sizes=neck,
        fusion_hidden_size=fusion,
        head_hidden_size=8 if tiny else 32,
    )
    torch.manual_seed(0)
    return DepthAnythingForDepthEstimation(config)


@dataclass(frozen=True)
class Options:
    device: str
    precision: str
    threads: int | None
    repeats: int
    boxes: int
    frames: int


def depth_folder(folder: Path, layout: str) -> Path:
    names = {
        "tiny": "tiny-depth-anything",
        "small": "Depth-Anything-V2-Small-hf",
        "base": "Depth-Anything-V2-Base-hf",
    }
    checkpoint = folder / names[layout]
    if not checkpoint.exists():
        depth_anything_model(layout).save_pretrained(checkpoint)  # type: ignore[attr-defined]
    return checkpoint


def depth_estimator(
    folder: Path, layout: str, options: Options, precision: str
) -> depth_anything.DepthAnythingV2:
    return depth_anything.DepthAnythingV2(
        depth_folder(folder, layout), device=options.device, precision=precision, threads=options.threads
    )


def bench_depth(folder: Path, layout: str, options: Options) -> None:
    frames = [frame(i) for i in range(options.repeats + 1)]
    timings = {}
    for precision in dict.fromkeys(("float32", options.precision)):
        estimator = depth_estimator(folder, layout, options, precision)
        timings[estimator.dtype] = median_timing(
            lambda i, e=estimator: e.estimate(frames[i], np.empty((0, 5))), options.repeats
        )
    height, width = depth_anything.model_input_shape(*FRAME_SHAPE)
    print(f"Depth Anything V2 {layout}, {parameters(estimator.model):.1f} M params, {height}x{width} input:")
    for dtype, timing in timings.items():
        print(f"    {dtype:8s} {timing} per frame  {ratio(timings['float32'], timing)}")


def segmenter_of(
    folder: Path, arch_name: str, options: Options, precision: str
) -> efficienttam.EfficientTAMSegmenter:
    import torch

    arch = efficienttam.ARCHITECTURES[arch_name]
    checkpoint = folder / arch.checkpoint_file
    if not checkpoint.exists():
        torch.manual_seed(0)
        torch.save({"model": efficienttam.build_model(arch).state_dict()}, checkpoint)
    return efficienttam.EfficientTAMSegmenter(
        checkpoint, arch=arch, device=options.device, precision=precision, threads=options.threads
    )


def bench_efficienttam(folder: Path, arch_name: str, options: Options) -> None:
    frames = [frame(100 + i) for i in range(options.repeats + 1)]
    detections, predictions = person_boxes(options.boxes), person_boxes(options.boxes, seed=8)
    rows = {}
    for precision in dict.fromkeys(("float32", options.precision)):
        segmenter = segmenter_of(folder, arch_name, options, precision)
        encoder = median_timing(lambda i, s=segmenter: s.image_embedding(frames[i].image), options.repeats)
        image = frames[-1].image  # its embedding is cached by now: the decoder alone is timed
        decoder = median_timing(
            lambda i, s=segmenter, im=image: (s.mask_logits(im, detections), s.mask_logits(im, predictions)),
            options.repeats,
        )
        logits = segmenter.mask_logits(image, detections)
        upsampling = median_timing(
            lambda i, ls=logits: [efficienttam.upsample_mask(one, FRAME_SHAPE, 0.0) for one in ls],
            options.repeats,
        ).per(len(logits))
        rows[segmenter.dtype] = (encoder, decoder, upsampling)
    size = efficienttam.ARCHITECTURES[arch_name].image_size
    batch = segmenter.boxes_per_batch or "all"
    print(f"EfficientTAM {arch_name}, {parameters(segmenter.model):.1f} M params, {size}x{size} input:")
    base = rows["float32"]
    for dtype, (encoder, decoder, upsampling) in rows.items():
        print(f"    {dtype:8s} image encoder    {encoder} per frame  {ratio(base[0], encoder)}")
        print(
            f"    {dtype:8s} mask decoder     {decoder} per frame ({options.boxes} detections + "
            f"{options.boxes} track boxes, {batch} per batch)  {ratio(base[1], decoder)}"
        )
        print(f"    {dtype:8s} mask upsampling  {upsampling} per box (CPU; random weights scatter the masks)")


def bench_end_to_end(folder: Path, layout: str, options: Options) -> None:
    """Depth + detection masks + the tracker prompting the segmenter, per new 1080p frame."""
    camera = Camera.from_fov(FRAME_SHAPE[1], FRAME_SHAPE[0], 60.0)
    base = person_boxes(options.boxes)
    rng = np.random.default_rng(9)
    contexts = [frame(200 + i) for i in range(options.frames + 1)]
    boxes = [np.hstack([base + rng.normal(0, 3, base.shape), np.full((len(base), 1), 0.9)]) for _ in contexts]
    results = {}
    for precision in dict.fromkeys(("float32", options.precision)):
        estimator = depth_estimator(folder, layout, options, precision)
        segmenter = segmenter_of(folder, "efficienttam_s", options, precision)
        tracker = GraspTracker(GRASPTRACK.replace(appearance=False))

        def step(i: int, estimator=estimator, segmenter=segmenter, tracker=tracker) -> None:
            context, dets = contexts[i], boxes[i]
            depth = estimator.estimate(context, dets)
            masks = segmenter.segment(context, dets[:, :4])
            inputs = FrameInputs(
                dets, depth, estimator.unit, masks, None, camera, lambda b: segmenter.segment(context, b)
            )
            tracker.update(inputs)

        step(0)  # warm-up (and the tracker's first tracks)
        synchronise()
        started = time.perf_counter()
        for i in range(1, len(contexts)):
            step(i)
        synchronise()
        results[segmenter.dtype] = options.frames / (time.perf_counter() - started)
    print(
        f"End to end, {FRAME_SHAPE[1]}x{FRAME_SHAPE[0]}, {options.boxes} people, "
        f"depth {layout} + EfficientTAM ViT-S + GRASPTrack:"
    )
    for dtype, fps in results.items():
        print(f"    {dtype:8s} {fps:7.2f} frames/s  {fps / results['float32']:5.2f}x float32's")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    parser.add_argument("--precision", default="auto", choices=["auto", "float32", "float16", "bfloat16"])
    parser.add_argument("--depth-size", default="base", choices=sorted(DEPTH_LAYOUTS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=None, help="end-to-end frames (default: 3 CPU, 30 GPU)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: usable cores)")
    parser.add_argument(
        "--boxes", type=int, default=16, help="detections per frame (and as many track boxes)"
    )
    parser.add_argument("--skip-real", action="store_true", help="only the tiny depth model")
    args = parser.parse_args()
    import_torch()  # first, so that the adapters' OpenMP wait policy applies (see torch_runtime)
    frames = args.frames or (3 if args.device == "cpu" else 30)
    options = Options(args.device, args.precision, args.threads, args.repeats, args.boxes, frames)
    with tempfile.TemporaryDirectory(prefix="bench_neural_") as tmp:
        folder = Path(tmp)
        bench_depth(folder, "tiny", options)
        if not args.skip_real:
            bench_depth(folder, args.depth_size, options)
            for arch_name in ("efficienttam_s", "efficienttam_s_512x512"):
                bench_efficienttam(folder, arch_name, options)
            bench_end_to_end(folder, args.depth_size, options)
    import torch

    # Another process on the same cores slows every number; the load average tells the reader.
    load = ", ".join(f"{value:.1f}" for value in os.getloadavg())
    device = torch.cuda.get_device_name() if args.device.startswith("cuda") else "CPU"
    print(f"torch {torch.__version__}, {device}, {torch.get_num_threads()} CPU threads, load average {load}")


if __name__ == "__main__":
    main()
