"""EfficientTAM box-prompted instance masks (the paper's ViT-S), from a local checkpoint only.

The model code comes from the `efficient-track-anything` 1.0 package (PyPI). That wheel installs it under
the top-level name `sam2` (so it cannot sit beside Meta's `sam2` package), ships no model configs (its
hydra `configs/` folder is empty) and its image transforms import torchvision. So the architecture is
wired here in code from the package's classes (ViT trunk, ViTDet neck, memory modules, SAM2Base with its
prompt encoder and mask decoder), with the values of the project's `efficienttam_{s,ti}[_512x512].yaml`,
and the checkpoint (`{"model": state_dict}`, e.g. efficienttam_s.pt) is loaded strictly, as the package's
builder does. Only modules free of torchvision are imported; importing the package runs
`hydra.initialize`, so hydra-core is needed at import time.

The image path reproduces the package's SAM2ImagePredictor (box prompts, one image) without torchvision:
- RGB / 255, resized to the model's square input (1024 x 1024; the aspect ratio is not kept, as the
  package does) bilinearly with antialiasing by torch.nn.functional.interpolate, which is the very call
  torchvision's Resize makes on tensors; then ImageNet mean/std.
- One image-encoder pass per frame, plus the no-memory embedding (the single-image path). The embeddings
  of the last two frames are cached under a hash of their pixels, so prompting the detections and then
  the tracks' predicted boxes on the same frame costs one encoder pass, also while the next frame's
  detections are segmented ahead (see pipeline).
- Each x1, y1, x2, y2 box becomes two corner points (labels 2 and 3) scaled to the square input, then the
  prompt encoder and the mask decoder, boxes batched in chunks (on CUDA all of a call's boxes at once: the
  detections of a frame in one batch, the tracker's box prompts on it in another, against the one
  cached image encoding).
- Precision: "auto" runs the encoder and decoder under float16 autocast on CUDA, float32 on the CPU;
  the logits come back as float32 either way.
- Multimask rule: the single-mask output (multimask_output=False, SAM 2's choice for box prompts) with the
  stability fallback the package's builder switches on by default: where that mask's stability score
  (IoU of its logits > +0.05 and > -0.05) is below 0.98, the multimask output with the highest predicted
  IoU replaces it.
- The mask logits (a quarter of the input side: 256 x 256 at 1024 px) are upsampled bilinearly
  (align_corners=False, torch's sampling grid) to the image size and thresholded at `mask_threshold`
  (0.0 logit), computed only in the window where a pixel can be positive, and returned as an
  InstanceMask crop, one per box, in order.
"""

from __future__ import annotations

import hashlib
import threading
import warnings
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputError, first_line
from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask
from tracker.perception.base import ModelStatus
from tracker.perception.pipeline import AHEAD_FRAMES
from tracker.perception.torch_runtime import (
    USER_CACHE_DIR,
    Precision,
    compute_dtype,
    file_sha256,
    hf_cache_file,
    import_torch,
    inference,
    model_search_dirs,
    torch_device,
)

HF_REPO = "yunyangx/efficient-track-anything"
CHECKPOINT_DIR = "efficient-track-anything"
"""Folder, inside each model directory, that holds the .pt files (the HF repository's name)."""
INSTALL = "pip install 'grasp-viewer[models]' && pip install --no-deps efficient-track-anything==1.0"
"""The models extra brings what the package imports at run time (hydra-core, tqdm and pytest, which its
`sam2.utils` imports for a download helper); --no-deps keeps its torchvision requirement out."""

_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)
EMBEDDINGS_KEPT = AHEAD_FRAMES + 1
"""Image embeddings kept: the frame the tracker prompts on and those perceived ahead meanwhile (with
fewer, the frames ahead could push out the frame in hand's before its prompts, encoding it twice)."""
CPU_BOXES_PER_BATCH = 16
"""Boxes decoded together on the CPU unless told otherwise (bounds the decoder's memory)."""
_STABILITY = {
    "dynamic_multimask_via_stability": True,
    "dynamic_multimask_stability_delta": 0.05,
    "dynamic_multimask_stability_thresh": 0.98,
}


@dataclass(frozen=True)
class EfficientTAMArch:
    """What differs between EfficientTAM variants; everything else is fixed by the package's SAM heads."""

    name: str
    embed_dim: int
    """ViT width."""
    depth: int
    """ViT blocks."""
    num_heads: int
    global_blocks: tuple[int, ...]
    """Blocks with global attention; the others attend within window_size x window_size windows."""
    image_size: int = 1024
    """Side of the square model input, in pixels."""
    hidden_dim: int = 256
    """Width of the neck, memory modules, prompt encoder and mask decoder."""
    window_size: int = 14

    @property
    def checkpoint_file(self) -> str:
        return f"{self.name}.pt"


ARCHITECTURES = {
    arch.name: arch
    for arch in (
        EfficientTAMArch("efficienttam_s", embed_dim=384, depth=12, num_heads=6, global_blocks=(2, 5, 8, 11)),
        EfficientTAMArch(
            "efficienttam_ti", embed_dim=192, depth=12, num_heads=3, global_blocks=(2, 5, 8, 11)
        ),
        EfficientTAMArch(
            "efficienttam_s_512x512",
            embed_dim=384,
            depth=12,
            num_heads=6,
            global_blocks=(2, 5, 8, 11),
            image_size=512,
        ),
        EfficientTAMArch(
            "efficienttam_ti_512x512",
            embed_dim=192,
            depth=12,
            num_heads=3,
            global_blocks=(2, 5, 8, 11),
            image_size=512,
        ),
    )
}
DEFAULT_ARCH = "efficienttam_s"
"""ViT-S at 1024 px, the model GRASPTrack uses."""


def fetch_command(arch: EfficientTAMArch) -> str:
    return f"hf download {HF_REPO} {arch.checkpoint_file} --local-dir {USER_CACHE_DIR / CHECKPOINT_DIR}"


def find_checkpoint(arch: EfficientTAMArch) -> tuple[tuple[str, ...], Path | None]:
    """Every place a variant's .pt file is looked for, and the first that exists (or None)."""
    candidates = [directory / CHECKPOINT_DIR / arch.checkpoint_file for directory in model_search_dirs()]
    repo_dir, cached = hf_cache_file(HF_REPO, arch.checkpoint_file)
    found = next((path for path in candidates if path.is_file()), cached)
    return tuple(str(p) for p in [*candidates, repo_dir]), found


def import_package() -> None:
    """Import EfficientTAM's model code, or say how to install it (and not Meta's `sam2`, which shares
    the name but has no ViT trunk)."""
    try:
        import sam2.modeling.backbones.vitdet  # noqa: F401
    except ImportError as error:
        missing = f"module {error.name!r}" if error.name else str(error)
        raise InputError(
            f"EfficientTAM's package cannot be imported: {missing} is missing; {INSTALL}"
        ) from None


def build_model(arch: EfficientTAMArch) -> Any:
    """The package's SAM2Base wired as the variant's yaml wires it, randomly initialised, in eval mode."""
    import_package()
    from sam2.modeling.backbones.image_encoder import ImageEncoder, ViTDetNeck
    from sam2.modeling.backbones.vitdet import ViT
    from sam2.modeling.memory_attention import MemoryAttention, MemoryAttentionLayer
    from sam2.modeling.memory_encoder import CXBlock, Fuser, MaskDownSampler, MemoryEncoder
    from sam2.modeling.position_encoding import PositionEmbeddingSine
    from sam2.modeling.sam.transformer import RoPEAttention
    from sam2.modeling.sam2_base import SAM2Base

    width, memory_width = arch.hidden_dim, 64
    trunk = ViT(
        patch_size=16,
        embed_dim=arch.embed_dim,
        depth=arch.depth,
        num_heads=arch.num_heads,
        mlp_ratio=4.0,
        qkv_bias=True,
        drop_path_rate=0.0,
        use_rel_pos=False,
        window_size=arch.window_size,
        window_block_indexes=[i for i in range(arch.depth) if i not in arch.global_blocks],
    )
    neck = ViTDetNeck(
        position_encoding=PositionEmbeddingSine(
            num_pos_feats=width, normalize=True, scale=None, temperature=10000
        ),
        d_model=width,
        backbone_channel_list=[arch.embed_dim],
        neck_norm="LN",
    )
    rope = {"rope_theta": 10000.0, "feat_sizes": [32, 32], "embedding_dim": width, "num_heads": 1}
    layer = MemoryAttentionLayer(
        activation="relu",
        dim_feedforward=2048,
        dropout=0.1,
        pos_enc_at_attn=False,
        self_attention=RoPEAttention(**rope, downsample_rate=1, dropout=0.1),
        d_model=width,
        pos_enc_at_cross_attn_keys=True,
        pos_enc_at_cross_attn_queries=False,
        cross_attention=RoPEAttention(
            **rope, rope_k_repeat=True, downsample_rate=1, dropout=0.1, kv_in_dim=memory_width
        ),
    )
    memory_encoder = MemoryEncoder(
        out_dim=memory_width,
        position_encoding=PositionEmbeddingSine(
            num_pos_feats=memory_width, normalize=True, scale=None, temperature=10000
        ),
        mask_downsampler=MaskDownSampler(embed_dim=width, kernel_size=3, stride=2, padding=1),
        in_dim=width,
        fuser=Fuser(
            layer=CXBlock(dim=width, kernel_size=7, padding=3, layer_scale_init_value=1e-6, use_dwconv=True),
            num_layers=2,
        ),
    )
    model = SAM2Base(
        image_encoder=ImageEncoder(trunk=trunk, neck=neck, scalp=0),
        memory_attention=MemoryAttention(d_model=width, pos_enc_at_input=True, layer=layer, num_layers=4),
        memory_encoder=memory_encoder,
        num_maskmem=7,
        image_size=arch.image_size,
        sigmoid_scale_for_mem_enc=20.0,
        sigmoid_bias_for_mem_enc=-10.0,
        use_mask_input_as_output_without_sam=True,
        directly_add_no_mem_embed=True,
        use_high_res_features_in_sam=False,
        multimask_output_in_sam=True,
        iou_prediction_use_sigmoid=True,
        use_obj_ptrs_in_encoder=True,
        add_tpos_enc_to_obj_ptrs=False,
        only_obj_ptrs_in_the_past_for_eval=True,
        pred_obj_scores=True,
        pred_obj_scores_mlp=True,
        fixed_no_obj_ptr=True,
        multimask_output_for_tracking=True,
        use_multimask_token_for_obj_ptr=True,
        multimask_min_pt_num=0,
        multimask_max_pt_num=1,
        use_mlp_for_obj_ptr_proj=True,
        sam_mask_decoder_extra_args=_STABILITY,
        compile_image_encoder=False,  # the yamls compile for GPUs; it changes no weights
    )
    return model.eval()


def _state_dict(path: Path) -> dict[str, Any]:
    torch = import_torch()
    if not path.is_file():
        raise InputError(f"EfficientTAM checkpoint {path} does not exist")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except (
        Exception
    ) as error:  # torch raises pickle, zip and runtime errors for files that are not checkpoints
        reason = first_line(error)
        raise InputError(f"{path}: not a PyTorch checkpoint ({reason})") from None
    state = checkpoint.get("model") if isinstance(checkpoint, dict) else None
    if not isinstance(state, dict):
        raise InputError(
            f"{path}: expected a checkpoint {{'model': state_dict}}, as the EfficientTAM releases are"
        )
    return state


def load_model(path: Path, arch: EfficientTAMArch, device: Any) -> Any:
    """The variant with the checkpoint's weights; every tensor must be there with its shape, none extra."""
    model = build_model(arch)
    state = _state_dict(path)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    reshaped = sorted(
        k for k in set(state) & set(expected) if tuple(state[k].shape) != tuple(expected[k].shape)
    )
    problems = [
        f"{len(keys)} {what} (e.g. {keys[0]})"
        for what, keys in (("missing", missing), ("unexpected", unexpected), ("of another shape", reshaped))
        if keys
    ]
    if problems:
        raise InputError(f"{path}: not an {arch.name} checkpoint: tensors {'; '.join(problems)}")
    model.load_state_dict(state, strict=True)
    return model.to(device).eval()


def _source_grid(source_size: int, target_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each target pixel along one axis: the lower and upper source pixel and the upper one's weight,
    on torch's bilinear grid with align_corners=False (float32, as torch computes it)."""
    scale = np.float32(source_size / target_size)
    position = np.maximum((np.arange(target_size, dtype=np.float32) + 0.5) * scale - 0.5, 0)
    lower = np.minimum(position.astype(np.intp), source_size - 1)
    upper = np.minimum(lower + 1, source_size - 1)
    return lower, upper, (position - lower).astype(np.float32)


def upsample_mask(logits: np.ndarray, image_shape: tuple[int, int], threshold: float) -> InstanceMask:
    """The pixels whose bilinearly upsampled logit exceeds `threshold`, computed only where that is
    possible: a bilinear value is a convex mix of its source pixels, so it can pass only near a source
    pixel that does."""
    empty = InstanceMask.empty()
    positive = logits > threshold
    if not positive.any():
        return empty
    pieces = []
    for axis, size in enumerate(image_shape):
        hit = np.flatnonzero(positive.any(axis=1 - axis))
        lower, upper, weight = _source_grid(logits.shape[axis], size)
        chosen = np.flatnonzero((upper >= hit[0]) & (lower <= hit[-1]))
        if chosen.size == 0:  # an image smaller than the logits can sample past every positive pixel
            return empty
        pieces.append((int(chosen[0]), lower[chosen], upper[chosen], weight[chosen]))
    (row0, top, bottom, wy), (col0, left, right, wx) = pieces
    rows = logits[top] * (1 - wy)[:, None] + logits[bottom] * wy[:, None]
    window = rows[:, left] * (1 - wx) + rows[:, right] * wx
    crop = InstanceMask.from_full(window > threshold)
    return InstanceMask(crop.x0 + col0, crop.y0 + row0, crop.bitmap) if crop.area else crop


class EfficientTAMSegmenter:
    """One instance mask per box prompt from an EfficientTAM checkpoint.

    checkpoint: the .pt file (default: `efficient-track-anything/<arch>.pt` in $GRASP_MODELS_DIR or
        ~/.cache/grasp-viewer/models, else the local Hugging Face cache of yunyangx/efficient-track-anything).
    arch: a variant in ARCHITECTURES (default "efficienttam_s", the paper's ViT-S) or an EfficientTAMArch.
    mask_threshold: logit above which a pixel belongs to the mask (0.0, the package's).
    boxes_per_batch: boxes decoded together (None: 16 on the CPU, all of a call's boxes on CUDA); bounds
        the decoder's memory, not its result (tested within float32 rounding).
    device: torch device, "cpu" (default), "cuda" or "cuda:N"; threads: CPU threads (default: usable cores).
    precision: "auto" (float16 autocast on CUDA, float32 on the CPU), "float32", "float16", "bfloat16".
    """

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        *,
        arch: str | EfficientTAMArch = DEFAULT_ARCH,
        mask_threshold: float = 0.0,
        boxes_per_batch: int | None = None,
        device: str = "cpu",
        precision: Precision = "auto",
        threads: int | None = None,
    ) -> None:
        if isinstance(arch, str):
            if arch not in ARCHITECTURES:
                raise InputError(f"unknown EfficientTAM variant {arch!r}; known: {', '.join(ARCHITECTURES)}")
            arch = ARCHITECTURES[arch]
        if boxes_per_batch is not None and boxes_per_batch < 1:
            raise InputError(f"boxes_per_batch must be at least 1, got {boxes_per_batch}")
        self.arch = arch
        if checkpoint is None:
            searched, found = find_checkpoint(arch)
            if found is None:
                raise InputError(
                    f"EfficientTAM checkpoint {arch.checkpoint_file} not found "
                    f"(searched {', '.join(searched)}); get it with: {fetch_command(arch)}"
                )
            checkpoint = found
        self.checkpoint = Path(checkpoint).expanduser()
        self.mask_threshold = float(mask_threshold)
        self.device = torch_device(device, threads)
        self.dtype = compute_dtype(self.device, precision)
        self.boxes_per_batch = boxes_per_batch or (CPU_BOXES_PER_BATCH if self.device.type == "cpu" else None)
        self.model = load_model(self.checkpoint, arch, self.device)
        self._embeddings: OrderedDict[bytes, Any] = OrderedDict()
        self._embeddings_lock = threading.Lock()

    @cached_property
    def _checkpoint_sha256(self) -> str:
        return file_sha256(self.checkpoint)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "efficienttam",
            "arch": asdict(self.arch),
            "checkpoint": str(self.checkpoint),
            "checkpoint_sha256": self._checkpoint_sha256,
            "input_size": self.arch.image_size,
            "preprocess": "square-resize-bilinear-antialias, imagenet-mean-std",
            "prompt": "box-corners",
            "multimask": "single-mask, stability fallback (delta 0.05, threshold 0.98) to best predicted IoU",
            "mask_upsample": "bilinear-align-corners-false",
            "mask_threshold": self.mask_threshold,
            "device": str(self.device),
            **({} if self.dtype == "float32" else {"precision": f"autocast-{self.dtype}"}),
        }

    def image_embedding(self, image: np.ndarray) -> Any:
        """The (1, C, S/16, S/16) image embedding with the no-memory embedding added; the last
        EMBEDDINGS_KEPT images' are kept, keyed by a hash of their pixels."""
        key = hashlib.blake2b(np.ascontiguousarray(image).data, digest_size=16)
        key.update(repr(image.shape).encode())
        digest = key.digest()
        with self._embeddings_lock:
            if digest in self._embeddings:
                return self._embeddings[digest]
        torch = import_torch()
        functional = torch.nn.functional
        size = self.arch.image_size
        with inference(self.device, self.dtype), _quiet_sdp_deprecation():
            pixels = torch.from_numpy(np.ascontiguousarray(image)).to(self.device)
            pixels = pixels.permute(2, 0, 1)[None].float() / 255.0
            pixels = functional.interpolate(
                pixels, (size, size), mode="bilinear", align_corners=False, antialias=True
            )
            mean = torch.tensor(_IMAGENET_MEAN, device=self.device).view(1, 3, 1, 1)
            std = torch.tensor(_IMAGENET_STD, device=self.device).view(1, 3, 1, 1)
            features = self.model.forward_image((pixels - mean) / std)["backbone_fpn"][-1]
            embedding = features + self.model.no_mem_embed.view(1, -1, 1, 1)
        with self._embeddings_lock:
            self._embeddings[digest] = embedding
            while len(self._embeddings) > EMBEDDINGS_KEPT:
                self._embeddings.popitem(last=False)
        return embedding

    def mask_logits(self, image: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """(K, S/4, S/4) float32 mask logits over the whole image, one per box (S: the input side)."""
        torch = import_torch()
        embedding = self.image_embedding(image)
        height, width = image.shape[:2]
        size = self.arch.image_size
        corners = boxes.reshape(-1, 2, 2) * np.array([size / width, size / height])
        prompt_encoder, decoder = self.model.sam_prompt_encoder, self.model.sam_mask_decoder
        chunks = []
        batch = self.boxes_per_batch or len(corners)
        with inference(self.device, self.dtype), _quiet_sdp_deprecation():
            dense_pe = prompt_encoder.get_dense_pe()
            for start in range(0, len(corners), batch):
                points = torch.as_tensor(corners[start : start + batch], dtype=torch.float32)
                points = points.to(self.device)
                labels = torch.tensor([[2, 3]], dtype=torch.int, device=self.device).repeat(len(points), 1)
                sparse, dense = prompt_encoder(points=(points, labels), boxes=None, masks=None)
                low_res, _, _, _ = decoder(
                    image_embeddings=embedding,
                    image_pe=dense_pe,
                    sparse_prompt_embeddings=sparse,
                    dense_prompt_embeddings=dense,
                    multimask_output=False,
                    repeat_image=len(points) > 1,
                    high_res_features=None,
                )
                chunks.append(low_res[:, 0].float().cpu().numpy())
        return np.concatenate(chunks)

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        prompts = np.asarray(boxes, dtype=np.float64)
        if prompts.size == 0:
            return []
        if prompts.ndim != 2 or prompts.shape[1] != 4 or not np.isfinite(prompts).all():
            raise InputError(
                f"frame {frame.index}: box prompts must be finite (K, 4) x1, y1, x2, y2, got {prompts.shape}"
            )
        image = frame.image
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or min(image.shape[:2]) == 0:
            raise InputError(
                f"frame {frame.index}: masks need an RGB uint8 (H, W, 3) image, "
                f"got {image.dtype} {image.shape}"
            )
        shape = (int(image.shape[0]), int(image.shape[1]))
        return [
            upsample_mask(logits, shape, self.mask_threshold) for logits in self.mask_logits(image, prompts)
        ]


@contextmanager
def _quiet_sdp_deprecation() -> Iterator[None]:
    """The package wraps attention in torch.backends.cuda.sdp_kernel, which torch deprecates on every call."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*sdp_kernel.*", category=FutureWarning)
        yield


def model_status() -> list[ModelStatus]:
    """Every EfficientTAM variant `grasp-viewer models` reports, with where its checkpoint was looked for."""
    statuses = []
    for arch in ARCHITECTURES.values():
        searched, found = find_checkpoint(arch)
        vit = "ViT-S" if arch.embed_dim == 384 else "ViT-Ti"
        note = f"{vit}, {arch.image_size} px" + (
            ", the paper's, default" if arch.name == DEFAULT_ARCH else ""
        )
        statuses.append(
            ModelStatus(
                adapter="--masks efficienttam",
                model=f"{arch.name} ({note})",
                searched=searched,
                found=None if found is None else str(found),
                fetch_command=fetch_command(arch),
            )
        )
    return statuses
