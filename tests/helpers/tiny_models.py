"""Tiny randomly initialised models of the real architectures (Depth Anything V2, EfficientTAM), saved as
the real checkpoints are, and the frames and images the adapters' tests feed them. Import only after
`pytest.importorskip` of torch and the model packages."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from tracker.io.sequence import FrameContext
from tracker.perception import efficienttam as et

FAST_INPUT = 70
"""A 5-patch network input: the code path of 518 at a fraction of the time, where the size does not matter."""


# The real variants' layout, shrunk: 3 ViT blocks (the last global), width 32, a 256 px input, 4x4 windows.
SHRUNK = {
    "depth": 3,
    "num_heads": 2,
    "global_blocks": (2,),
    "image_size": 256,
    "hidden_dim": 32,
    "window_size": 4,
}
TINY = et.EfficientTAMArch("efficienttam_tiny_test", embed_dim=32, **SHRUNK)
WIDER = et.EfficientTAMArch("efficienttam_wider_test", embed_dim=48, **SHRUNK)
BOXES = np.array([[10.0, 12.0, 60.0, 100.0], [80.0, 20.0, 150.0, 110.0], [0.0, 0.0, 159.0, 119.0]])


def tiny_depth_anything(kind: str = "relative", hidden_size: int = 32) -> object:
    """A Depth Anything V2 of the Small layout, shrunk: a 4-layer DINOv2 of width `hidden_size`."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    backbone = Dinov2Config(
        hidden_size=hidden_size,
        num_hidden_layers=4,
        num_attention_heads=2,
        mlp_ratio=2,
        patch_size=14,
        image_size=518,
        out_indices=[1, 2, 3, 4],
        apply_layernorm=True,
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=hidden_size,
        patch_size=14,
        neck_hidden_sizes=[8, 16, 32, 64],
        fusion_hidden_size=16,
        head_hidden_size=8,
        depth_estimation_type=kind,
        max_depth=20 if kind == "metric" else 1,
    )
    torch.manual_seed(0)
    model = DepthAnythingForDepthEstimation(config)
    with torch.no_grad():
        # Random weights leave the final ReLU almost all zero (a flat map); a positive bias gives texture.
        model.head.conv3.bias.fill_(1.0)
    return model


def save_checkpoint(arch: et.EfficientTAMArch, path: Path, seed: int = 0) -> Path:
    import torch

    torch.manual_seed(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"model": et.build_model(arch).state_dict()}, path)
    return path


def frame_of(image: np.ndarray, index: int = 1) -> FrameContext:
    return FrameContext(sequence=SimpleNamespace(image=lambda _: image), index=index)  # type: ignore[arg-type]


def random_image(seed: int, shape: tuple[int, int] = (120, 160)) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (*shape, 3), dtype=np.uint8)
