"""CPU timings of the torch adapters on random weights of the real architectures (printed, not asserted).

- Depth Anything V2: a tiny model and the real-size ViT-S (Small) at the default 518 px, on a MOT17-sized
  1920 x 1080 frame (network input 518 x 924): ms per frame, preprocessing and resize back included.
- EfficientTAM ViT-S at 1024 px (and its 512 px variant): image-encoder ms per frame (a new frame each
  time), then on that cached frame the decoder ms per box and the mask upsampling ms per box.

Every model is saved to a temporary folder in its release format and loaded through the public
constructor, the path real weights take. Weights are random, so the timings hold and the outputs mean
nothing. Run: python benchmarks/bench_neural.py [--repeats 3] [--threads N] [--boxes 16] [--skip-real]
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

from tracker.io.sequence import FrameContext
from tracker.perception import depth_anything, efficienttam
from tracker.perception.torch_runtime import import_torch

FRAME_SHAPE = (1080, 1920)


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


def median_timing(run: Callable[[int], object], repeats: int) -> Timing:
    """Timing of run(i) for i = 1..repeats, after one untimed warm-up run(0)."""
    run(0)
    walls, cpus = [], []
    for i in range(1, repeats + 1):
        wall, cpu = time.perf_counter(), time.process_time()
        run(i)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return Timing(1000.0 * statistics.median(walls), 1000.0 * statistics.median(cpus))


def parameters(model: object) -> float:
    return sum(p.numel() for p in model.parameters()) / 1e6  # type: ignore[attr-defined]


def frame(seed: int) -> FrameContext:
    image = np.random.default_rng(seed).integers(0, 256, (*FRAME_SHAPE, 3), dtype=np.uint8)
    return FrameContext(sequence=SimpleNamespace(image=lambda _: image), index=seed)  # type: ignore[arg-type]


def depth_anything_model(real_size: bool) -> object:
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config
    from transformers.utils import logging

    logging.disable_progress_bar()  # save_pretrained's bar would break up the table

    width, layers, heads = (384, 12, 6) if real_size else (32, 4, 2)
    backbone = Dinov2Config(
        hidden_size=width,
        num_hidden_layers=layers,
        num_attention_heads=heads,
        image_size=518,
        patch_size=14,
        out_indices=[3, 6, 9, 12] if real_size else [1, 2, 3, 4],
        apply_layernorm=True,
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=width,
        patch_size=14,
        neck_hidden_sizes=[48, 96, 192, 384] if real_size else [8, 16, 32, 64],
        fusion_hidden_size=64 if real_size else 16,
        head_hidden_size=32 if real_size else 8,
    )
    torch.manual_seed(0)
    return DepthAnythingForDepthEstimation(config)


def bench_depth(folder: Path, repeats: int, threads: int | None, real_size: bool) -> None:
    name = "ViT-S (Small)" if real_size else "tiny (4 x 32)"
    checkpoint = folder / ("Depth-Anything-V2-Small-hf" if real_size else "tiny-depth-anything")
    depth_anything_model(real_size).save_pretrained(checkpoint)  # type: ignore[attr-defined]
    estimator = depth_anything.DepthAnythingV2(checkpoint, threads=threads)
    frames = [frame(i) for i in range(repeats + 1)]
    timing = median_timing(lambda i: estimator.estimate(frames[i], np.empty((0, 5))), repeats)
    height, width = depth_anything.model_input_shape(*FRAME_SHAPE)
    print(
        f"Depth Anything V2 {name}, {parameters(estimator.model):.1f} M params, {height}x{width} input: "
        f"{timing} per frame"
    )


def bench_efficienttam(folder: Path, arch_name: str, repeats: int, threads: int | None, boxes: int) -> None:
    import torch

    arch = efficienttam.ARCHITECTURES[arch_name]
    checkpoint = folder / arch.checkpoint_file
    torch.manual_seed(0)
    torch.save({"model": efficienttam.build_model(arch).state_dict()}, checkpoint)
    segmenter = efficienttam.EfficientTAMSegmenter(checkpoint, arch=arch, threads=threads)
    frames = [frame(100 + i) for i in range(repeats + 1)]
    encoder = median_timing(lambda i: segmenter.image_embedding(frames[i].image), repeats)
    rng = np.random.default_rng(7)
    corner = rng.uniform([0, 0], [FRAME_SHAPE[1] - 200, FRAME_SHAPE[0] - 400], (boxes, 2))
    prompts = np.hstack([corner, corner + rng.uniform([40, 100], [200, 400], (boxes, 2))])
    image = frames[-1].image  # its embedding is cached by now: the decoder alone is timed
    decoder = median_timing(lambda i: segmenter.mask_logits(image, prompts), repeats).per(boxes)
    logits = segmenter.mask_logits(image, prompts)
    upsampling = median_timing(
        lambda i: [efficienttam.upsample_mask(one, FRAME_SHAPE, 0.0) for one in logits], repeats
    ).per(boxes)
    size = arch.image_size
    print(f"EfficientTAM {arch_name}, {parameters(segmenter.model):.1f} M params, {size}x{size} input:")
    print(f"    image encoder    {encoder} per frame")
    print(f"    mask decoder     {decoder} per box ({boxes} boxes, {segmenter.boxes_per_batch} per batch)")
    print(f"    mask upsampling  {upsampling} per box (random weights: masks scattered over the frame)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: usable cores)")
    parser.add_argument("--boxes", type=int, default=16, help="box prompts per frame for the decoder timing")
    parser.add_argument("--skip-real", action="store_true", help="only the tiny depth model")
    args = parser.parse_args()
    import_torch()  # first, so that the adapters' OpenMP wait policy applies (see torch_runtime)
    with tempfile.TemporaryDirectory(prefix="bench_neural_") as tmp:
        folder = Path(tmp)
        bench_depth(folder, args.repeats, args.threads, real_size=False)
        if not args.skip_real:
            bench_depth(folder, args.repeats, args.threads, real_size=True)
            for arch_name in ("efficienttam_s", "efficienttam_s_512x512"):
                bench_efficienttam(folder, arch_name, args.repeats, args.threads, args.boxes)
    import torch

    # Another process on the same cores slows every number; the load average tells the reader.
    load = ", ".join(f"{value:.1f}" for value in os.getloadavg())
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, load average {load}")


if __name__ == "__main__":
    main()
