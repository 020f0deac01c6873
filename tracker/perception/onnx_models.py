"""ONNX model files: where they are looked for, and loading them into a checked onnxruntime session.

Weights are local files only (nothing is downloaded). A model directory holds `detector/<file>.onnx` and
`reid/<file>.onnx`; directories are searched in this order: each entry of $GRASP_MODELS_DIR (separated by
os.pathsep), then ~/.cache/grasp-viewer/models. Sessions run on the CPU execution provider.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputError, first_line
from tracker.perception.base import ModelStatus

MODELS_DIR_ENV = "GRASP_MODELS_DIR"
USER_CACHE_DIR = Path("~/.cache/grasp-viewer/models")

_ONNX_FLOAT_TYPES = {"tensor(float)": np.dtype(np.float32), "tensor(float16)": np.dtype(np.float16)}


def model_search_dirs() -> list[Path]:
    """The model directories, in search order ($GRASP_MODELS_DIR entries, then the user cache)."""
    entries = os.environ.get(MODELS_DIR_ENV, "").split(os.pathsep)
    return [Path(entry).expanduser() for entry in entries if entry] + [USER_CACHE_DIR.expanduser()]


def find_weights(relative_path: str) -> tuple[tuple[Path, ...], Path | None]:
    """Every place `relative_path` (e.g. "detector/yolox_nano_416x416.onnx") is looked for, and the first
    existing file, or None."""
    candidates = tuple(directory / relative_path for directory in model_search_dirs())
    return candidates, next((path for path in candidates if path.is_file()), None)


@dataclass(frozen=True)
class KnownWeights:
    """A weights file an adapter knows: where it lives under the model folders, its name, how to get it."""

    relative_path: str
    name: str
    fetch: Callable[[Path], str]
    """The command a user with internet runs to put the file at the given path."""


def weights_statuses(adapter: str, known: Sequence[KnownWeights]) -> list[ModelStatus]:
    """What `grasp-viewer models` prints for an adapter's known weights."""
    statuses = []
    for weights in known:
        searched, found = find_weights(weights.relative_path)
        statuses.append(
            ModelStatus(
                adapter=adapter,
                model=weights.name,
                searched=tuple(str(p) for p in searched),
                found=None if found is None else str(found),
                fetch_command=weights.fetch(USER_CACHE_DIR / weights.relative_path),
            )
        )
    return statuses


def default_weights(weights: KnownWeights, what: str) -> Path:
    """The default weights from the model folders, or InputError saying where it looked and how to fetch."""
    searched, found = find_weights(weights.relative_path)
    if found is None:
        raise InputError(
            f"no {what} weights given and none found at {', '.join(map(str, searched))}; "
            f"get them with: {weights.fetch(USER_CACHE_DIR / weights.relative_path)}"
        )
    return found


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def cpu_threads() -> int:
    """The cores this process may run on (sched affinity, which honours container CPU limits)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class OnnxModel:
    """A loaded single-input image model: NCHW input, None for dimensions the graph leaves dynamic."""

    path: Path
    sha256: str
    session: Any
    input_name: str
    input_shape: tuple[int | None, int, int | None, int | None]
    input_dtype: np.dtype
    output_shape: tuple[int | None, ...]

    @property
    def batch_size(self) -> int | None:
        """The fixed batch size of the graph, or None when any batch size is allowed."""
        return self.input_shape[0]

    def shape_text(self) -> str:
        return "[" + ", ".join("?" if d is None else str(d) for d in self.input_shape) + "]"

    def run(self, batch: np.ndarray) -> np.ndarray:
        """The first output for an NCHW float batch, as float32."""
        outputs = self.session.run(None, {self.input_name: batch.astype(self.input_dtype, copy=False)})
        return np.asarray(outputs[0], dtype=np.float32)


def _dimension(value: object) -> int | None:
    return value if isinstance(value, int) and value > 0 else None


def load_onnx_model(path: Path, *, what: str, threads: int | None = None) -> OnnxModel:
    """Open an ONNX image model whose single input is a float [N, 3, H, W] tensor.

    `what` names the model in errors ("YOLOX detector"). A missing file, a file onnxruntime cannot load
    or an input of another rank, channel count or type raises InputError naming the file and the shape.
    Threads default to the usable cores and do not spin while idle; inter-op parallelism is off (one image
    model, sequential graph).
    """
    import onnxruntime

    path = Path(path).expanduser()
    if not path.is_file():
        raise InputError(f"{what} weights {path} do not exist")
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = threads or cpu_threads()
    options.inter_op_num_threads = 1
    options.execution_mode = onnxruntime.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 3  # onnxruntime's shape-inference chatter is not the user's problem
    # Idle worker threads sleep instead of spinning: between model runs the same cores do GrabCut, depth
    # priors and tracking, and on a busy 2-core machine spinning made a detect+ReID+GrabCut frame 2x slower.
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as error:  # onnxruntime raises its own pybind exception types for unreadable files
        reason = first_line(error)
        raise InputError(f"{path}: cannot load {what} as an ONNX model ({reason})") from None
    inputs = session.get_inputs()
    if len(inputs) != 1:
        names = ", ".join(i.name for i in inputs)
        raise InputError(f"{path}: {what} model has {len(inputs)} inputs ({names}); expected one image input")
    spec = inputs[0]
    shape = tuple(_dimension(d) for d in spec.shape)
    found = f"input {spec.name!r} {list(spec.shape)} {spec.type}"
    if len(shape) != 4 or shape[1] != 3 or spec.type not in _ONNX_FLOAT_TYPES:
        raise InputError(f"{path}: {what} model has {found}; expected a float [N, 3, H, W] image tensor")
    output_shape = tuple(_dimension(d) for d in session.get_outputs()[0].shape)
    return OnnxModel(
        path=path,
        sha256=file_sha256(path),
        session=session,
        input_name=spec.name,
        input_shape=(shape[0], 3, shape[2], shape[3]),
        input_dtype=_ONNX_FLOAT_TYPES[spec.type],
        output_shape=output_shape,
    )


def resolve_input_size(model: OnnxModel, requested: tuple[int, int] | None, what: str) -> tuple[int, int]:
    """(height, width) the model is fed: its static size, or `requested` for a dynamic graph.

    A requested size that contradicts a static one, or a dynamic graph without a requested size, is an
    InputError naming the model and its input shape.
    """
    static = (model.input_shape[2], model.input_shape[3])
    if static[0] is not None and static[1] is not None:
        if requested is not None and tuple(requested) != static:
            raise InputError(
                f"{model.path}: {what} model input is {model.shape_text()}, "
                f"but an input size of {requested[0]}x{requested[1]} (HxW) was asked for"
            )
        return static[0], static[1]
    if requested is None:
        raise InputError(
            f"{model.path}: {what} model input {model.shape_text()} has a dynamic height or width; "
            "give the input size (height, width) explicitly"
        )
    height, width = (int(v) for v in requested)
    if (static[0] is not None and static[0] != height) or (static[1] is not None and static[1] != width):
        raise InputError(
            f"{model.path}: {what} model input is {model.shape_text()}, but {height}x{width} was asked for"
        )
    return height, width
