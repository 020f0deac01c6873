"""What the torch model adapters share: torch imported on demand, the thread count, the device, and where
local weights are found (the project's model directories, then the Hugging Face cache).

Nothing here imports torch at module import; `import tracker` stays light. Weights are never downloaded:
the Hugging Face cache is read as a folder layout (`models--<org>--<name>/snapshots/<revision>/`), which is
what HF_HUB_OFFLINE=1 loading would see, without importing huggingface_hub.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

from tracker.errors import InputError

# One definition of the model directories for every adapter (ONNX and torch alike).
from tracker.perception.onnx_models import USER_CACHE_DIR, cpu_threads, file_sha256, model_search_dirs

__all__ = [
    "USER_CACHE_DIR",
    "file_sha256",
    "hf_cache_dir",
    "hf_cache_file",
    "import_torch",
    "inference",
    "model_search_dirs",
    "torch_device",
]

Precision = Literal["auto", "float32", "float16", "bfloat16"]
PRECISIONS: tuple[Precision, ...] = ("auto", "float32", "float16", "bfloat16")
"""What the torch adapters compute in. "auto": float16 on CUDA (the ViTs and SAM heads run in half
precision under autocast, softmax and norms stay float32), float32 on the CPU, where half precision is
slower and the CPU path is the reference the GPU path is checked against."""


def import_torch() -> ModuleType:
    """torch, or InputError saying how to install the CPU build (an unpinned install pulls CUDA).

    Before torch's first import, OMP_WAIT_POLICY defaults to PASSIVE (an explicit setting is kept): with
    OpenMP's spin-waiting, two torch threads on a 2-core machine that anything else also uses (another
    process, onnxruntime's spinning pool) ran Depth Anything about 10x slower (4.3 s vs 0.33 s a frame).
    """
    if "torch" not in sys.modules:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    try:
        import torch
    except ImportError:
        raise InputError("torch is not installed; install its CPU build (see pyproject.toml)") from None
    return torch


def torch_device(device: str, threads: int | None) -> Any:
    """The torch.device for "cpu", "cuda" or "cuda:N", with the CPU thread count set to `threads` (default:
    the usable cores; torch's own default counts the host's cores and oversubscribes containers). The thread
    count is process-wide in torch, so every adapter sets the same default."""
    torch = import_torch()
    torch.set_num_threads(threads or cpu_threads())
    try:
        chosen = torch.device(device)
    except RuntimeError:
        raise InputError(f"unknown torch device {device!r}; use cpu, cuda or cuda:N") from None
    if chosen.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device {device!r} asked for, but this torch has no usable CUDA device")
    if chosen.type not in ("cpu", "cuda"):
        raise InputError(f"device {device!r} is not supported; use cpu, cuda or cuda:N")
    return chosen


def hf_cache_dir() -> Path:
    """The Hugging Face hub cache folder, resolved from the environment as huggingface_hub does."""
    if os.environ.get("HF_HUB_CACHE"):
        return Path(os.environ["HF_HUB_CACHE"]).expanduser()
    if os.environ.get("HUGGINGFACE_HUB_CACHE"):  # the older name of the same setting
        return Path(os.environ["HUGGINGFACE_HUB_CACHE"]).expanduser()
    if os.environ.get("HF_HOME"):
        return Path(os.environ["HF_HOME"]).expanduser() / "hub"
    xdg_cache = Path(os.environ.get("XDG_CACHE_HOME") or "~/.cache").expanduser()
    return xdg_cache / "huggingface" / "hub"


def hf_cache_file(repo_id: str, filename: str) -> tuple[Path, Path | None]:
    """Where `filename` of model repo `repo_id` lies in the local HF cache: (the repo's cache folder, the
    file in the snapshot that refs/main names, else in the newest snapshot that has it, or None)."""
    repo_dir = hf_cache_dir() / ("models--" + repo_id.replace("/", "--"))
    ref = repo_dir / "refs" / "main"
    if ref.is_file():
        pinned = repo_dir / "snapshots" / ref.read_text().strip() / filename
        if pinned.exists():
            return repo_dir, pinned
    snapshots = repo_dir / "snapshots"
    candidates = [path / filename for path in snapshots.iterdir()] if snapshots.is_dir() else []
    existing = sorted((p for p in candidates if p.exists()), key=lambda p: p.parent.stat().st_mtime)
    return repo_dir, existing[-1] if existing else None


def compute_dtype(device: Any, precision: Precision) -> str:
    """ "float32", "float16" or "bfloat16": what `precision` means on `device` (InputError if unusable)."""
    if precision not in PRECISIONS:
        raise InputError(f"unknown precision {precision!r}; use {', '.join(PRECISIONS)}")
    if precision == "auto":
        return "float16" if device.type == "cuda" else "float32"
    if precision == "float16" and device.type != "cuda":
        raise InputError("float16 needs a CUDA device; on the CPU use float32 or bfloat16")
    return precision


@contextlib.contextmanager
def inference(device: Any, dtype: str) -> Iterator[None]:
    """torch.inference_mode, with autocast to `dtype` unless it is float32."""
    torch = import_torch()
    with torch.inference_mode():
        if dtype == "float32":
            yield
        else:
            with torch.autocast(device_type=device.type, dtype=getattr(torch, dtype)):
                yield
