"""Precomputed perception read from files (`--depth precomputed`, `--masks precomputed`,
`--reid precomputed`): maps, masks and embeddings made by another program, one file per frame named
after the frame like MOT images (`000001.png`, `000001.npy`, `000001.npz`).

Depth (one file per frame in a folder):
- `NNNNNN.png`: 16-bit single-channel PNG in millimetres, 0 = invalid (the usual RGB-D convention);
  read as metres.
- `NNNNNN.npy`: float (H, W) in the provider's unit (metres by default). NaN and infinite pixels are
  masked out as invalid (NaN), counted, and warned about once per provider.
The map must have the image's size; a PNG wins when both files exist.

Masks (one file per frame in a folder), each mask tied to the box it belongs to:
- `NNNNNN.npz` (the native format, written by `write_mask_npz`): `image_shape` (2,) H, W; `boxes`
  (K, 4) x1, y1, x2, y2; `origins` (K, 2) x0, y0 and `shapes` (K, 2) h, w of each mask crop; `bits`, the
  crops' pixels in raster order, concatenated and bit-packed (np.packbits). Masks may overlap.
- `NNNNNN.png`: a 16-bit (or 8-bit) instance-id image, 0 = background, one id per object (MOTS-style);
  each id's box is the bounding box of its pixels. Cannot represent overlapping masks.
A box prompt gets the stored mask whose box overlaps it most, if that IoU reaches `min_iou`; otherwise
the box itself as the mask (`missing="box"`) or an empty mask (`missing="empty"`), counted either way.

Embeddings, rows in the order of the frame's detections (their count must match):
- a folder of `NNNNNN.npy` (K, D) files, or one `.npz` file whose arrays are named `NNNNNN`.
A frame with no boxes needs no file. Rows are L2-normalised on reading.
"""

from __future__ import annotations

import hashlib
import threading
import warnings
import zipfile
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from scipy import ndimage

from tracker.depth_units import DepthUnit
from tracker.errors import InputError
from tracker.io.atomic import atomic_file
from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask
from tracker.perception.box_masks import as_boxes
from tracker.perception.reid import l2_normalise

MissingMask = Literal["box", "empty"]

# What np.load raises for a missing, truncated or corrupt .npy / .npz file.
_UNREADABLE = (OSError, ValueError, EOFError, zipfile.BadZipFile)


def frame_stem(frame: int) -> str:
    """The file name stem of a frame, as MOT image names: 000001."""
    return f"{frame:06d}"


def path_fingerprint(path: Path) -> str:
    """A cheap identity of a file or a folder's files (names, sizes, modification times), for describe():
    editing or replacing any file changes it."""
    path = Path(path)
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    digest = hashlib.sha256()
    for file in files:
        stat = file.stat()
        digest.update(f"{file.name}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()


def _require_folder(folder: Path, what: str) -> Path:
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: precomputed {what} folder does not exist")
    return folder


def _read_png(path: Path, frame: int) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path}: cannot decode the PNG of frame {frame}")
    if image.ndim != 2:
        raise InputError(f"{path}: frame {frame} has {image.shape[2]} channels; expected one")
    return image


def _check_size(path: Path, array: np.ndarray, frame: FrameContext, what: str) -> None:
    height, width = frame.image_shape
    if array.shape[:2] != (height, width):
        raise InputError(
            f"{path}: {what} is {array.shape[1]}x{array.shape[0]} but frame {frame.index} is {width}x{height}"
        )


class PrecomputedDepth:
    """Depth maps from a folder of 16-bit millimetre PNGs or float .npy files (see the module).

    folder: the folder holding NNNNNN.png / NNNNNN.npy.
    unit: the unit of .npy maps ("m" or "relative255"); PNG maps are millimetres, so they need "m".
    """

    uses_detections = False

    def __init__(self, folder: Path, *, unit: DepthUnit = "m") -> None:
        if unit not in ("m", "relative255"):
            raise InputError(f"precomputed depth unit must be 'm' or 'relative255', got {unit!r}")
        self.folder = _require_folder(folder, "depth")
        self.unit: DepthUnit = unit
        self.fingerprint = path_fingerprint(self.folder)
        self.nonfinite_pixels = 0
        """NaN or infinite pixels masked out so far, over all frames."""
        self._warned = False
        self._counting = threading.Lock()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "precomputed",
            "folder": str(self.folder.resolve()),
            "fingerprint": self.fingerprint,
            "unit": self.unit,
        }

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        stem = self.folder / frame_stem(frame.index)
        png, npy = stem.with_suffix(".png"), stem.with_suffix(".npy")
        if png.is_file():
            if self.unit != "m":
                raise InputError(f"{png}: 16-bit PNG depth is in millimetres, but the unit is {self.unit}")
            millimetres = _read_png(png, frame.index)
            if millimetres.dtype != np.uint16:
                raise InputError(
                    f"{png}: depth PNG of frame {frame.index} is {millimetres.dtype}; expected 16-bit"
                )
            _check_size(png, millimetres, frame, "depth map")
            depth = millimetres.astype(np.float32) / 1000.0
            depth[millimetres == 0] = np.nan
            return depth
        if not npy.is_file():
            raise InputError(
                f"{self.folder}: no depth map for frame {frame.index} ({png.name} or {npy.name})"
            )
        try:
            array = np.load(npy, allow_pickle=False)
        except _UNREADABLE as error:
            raise InputError(f"{npy}: cannot read the depth map of frame {frame.index} ({error})") from None
        if array.ndim != 2 or not np.issubdtype(array.dtype, np.floating):
            raise InputError(
                f"{npy}: depth of frame {frame.index} is {array.dtype} {array.shape}; expected float (H, W)"
            )
        _check_size(npy, array, frame, "depth map")
        depth = array.astype(np.float32)
        nonfinite = ~np.isfinite(depth)
        count = int(np.count_nonzero(nonfinite))
        if count:
            depth[nonfinite] = np.nan
            with self._counting:  # frames perceived side by side count here at once
                self.nonfinite_pixels += count
                first, self._warned = not self._warned, True
            if first:
                warnings.warn(
                    f"{npy}: {count} NaN or infinite depth pixels in frame {frame.index} masked out as "
                    "invalid (later frames are counted without another warning)",
                    UserWarning,
                    stacklevel=2,
                )
        return depth


def write_mask_npz(
    path: Path, image_shape: tuple[int, int], boxes: np.ndarray, masks: list[InstanceMask]
) -> None:
    """Write one frame's masks in the native .npz layout (see the module), atomically."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(masks) != boxes.shape[0]:
        raise ValueError(f"got {len(masks)} masks for {boxes.shape[0]} boxes")
    bits = [m.bitmap.ravel() for m in masks]
    with atomic_file(Path(path)) as out:
        np.savez_compressed(
            out,
            image_shape=np.array(image_shape, np.int64),
            boxes=boxes,
            origins=np.array([[m.x0, m.y0] for m in masks], np.int64).reshape(-1, 2),
            shapes=np.array([m.bitmap.shape for m in masks], np.int64).reshape(-1, 2),
            bits=np.packbits(np.concatenate(bits)) if bits else np.zeros(0, np.uint8),
        )


def read_mask_npz(path: Path) -> tuple[tuple[int, int], np.ndarray, list[InstanceMask]]:
    """(image shape, boxes (K, 4), masks) from a native mask file; InputError when it is inconsistent."""
    keys = ("image_shape", "boxes", "origins", "shapes", "bits")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in keys if k in data.files}
    except _UNREADABLE as error:
        raise InputError(f"{path}: cannot read mask file ({error})") from None
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise InputError(f"{path}: mask file lacks {', '.join(missing)}")
    image_shape, boxes, origins, shapes, bits = (arrays[k] for k in keys)
    count = boxes.shape[0] if boxes.ndim == 2 else -1
    if (
        image_shape.shape != (2,)
        or boxes.shape != (count, 4)
        or origins.shape != (count, 2)
        or shapes.shape != (count, 2)
        or (shapes < 0).any()
    ):
        raise InputError(f"{path}: mask file arrays have inconsistent shapes")
    sizes = shapes.prod(axis=1)
    if bits.dtype != np.uint8 or bits.size != (int(sizes.sum()) + 7) // 8:
        raise InputError(
            f"{path}: mask file holds {bits.size} bytes of pixels, expected {(int(sizes.sum()) + 7) // 8}"
        )
    pixels = np.unpackbits(bits, count=int(sizes.sum())).astype(bool)
    crops = np.split(pixels, np.cumsum(sizes)[:-1]) if count else []
    masks = [
        InstanceMask(int(x0), int(y0), crop.reshape(int(h), int(w)))
        for (x0, y0), (h, w), crop in zip(origins, shapes, crops, strict=True)
    ]
    return (int(image_shape[0]), int(image_shape[1])), boxes.astype(np.float64), masks


def read_id_png(path: Path, frame: int) -> tuple[tuple[int, int], np.ndarray, list[InstanceMask]]:
    """(image shape, boxes (K, 4), masks) from an instance-id PNG, one instance per non-zero id, by id."""
    ids = _read_png(path, frame)
    labels = np.zeros(ids.shape, np.int32)
    foreground = ids != 0
    _, inverse = np.unique(ids[foreground], return_inverse=True)
    labels[foreground] = inverse + 1  # consecutive labels 1..K, as find_objects wants
    boxes, masks = [], []
    for label, (rows, cols) in enumerate(ndimage.find_objects(labels), start=1):
        masks.append(InstanceMask(cols.start, rows.start, labels[rows, cols] == label))
        boxes.append([cols.start, rows.start, cols.stop, rows.stop])
    return ids.shape, np.array(boxes, np.float64).reshape(-1, 4), masks


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix (len(a), len(b)) of x1, y1, x2, y2 boxes."""
    width = np.clip(
        np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None
    )
    height = np.clip(
        np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None
    )
    overlap = width * height
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - overlap
    return np.divide(overlap, union, out=np.zeros_like(overlap), where=union > 0)


class PrecomputedMasks:
    """Masks from a folder of per-frame .npz files (native) or instance-id PNGs (see the module).

    folder: the folder holding NNNNNN.npz / NNNNNN.png.
    min_iou: a prompt box takes a stored mask whose box has at least this IoU with it (0.5).
    missing: what a prompt without such a mask gets: "box" (the box as the mask) or "empty".
    """

    def __init__(self, folder: Path, *, min_iou: float = 0.5, missing: MissingMask = "box") -> None:
        if missing not in ("box", "empty"):
            raise InputError(f"precomputed masks: missing must be 'box' or 'empty', got {missing!r}")
        if not 0.0 < min_iou <= 1.0:
            raise InputError(f"precomputed masks: min_iou must be in (0, 1], got {min_iou}")
        self.folder = _require_folder(folder, "mask")
        self.fingerprint = path_fingerprint(self.folder)
        self.min_iou = float(min_iou)
        self.missing: MissingMask = missing
        self.unmatched_prompts = 0
        """Prompts that got the `missing` mask so far."""

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "precomputed",
            "folder": str(self.folder.resolve()),
            "fingerprint": self.fingerprint,
            "min_iou": self.min_iou,
            "missing": self.missing,
        }

    def _read(self, frame: FrameContext) -> tuple[np.ndarray, list[InstanceMask]]:
        stem = self.folder / frame_stem(frame.index)
        npz, png = stem.with_suffix(".npz"), stem.with_suffix(".png")
        if npz.is_file():
            path = npz
            shape, boxes, masks = read_mask_npz(npz)
        elif png.is_file():
            path = png
            shape, boxes, masks = read_id_png(png, frame.index)
        else:
            raise InputError(f"{self.folder}: no masks for frame {frame.index} ({npz.name} or {png.name})")
        height, width = frame.image_shape
        if shape != (height, width):
            raise InputError(
                f"{path}: masks are {shape[1]}x{shape[0]} but frame {frame.index} is {width}x{height}"
            )
        return boxes, masks

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        prompts = as_boxes(boxes)
        if prompts.shape[0] == 0:
            return []
        stored_boxes, stored_masks = self._read(frame)
        iou = box_iou(prompts, stored_boxes) if stored_masks else np.zeros((len(prompts), 0))
        result = []
        for index, prompt in enumerate(prompts):
            best = int(np.argmax(iou[index])) if iou.shape[1] else -1
            if best >= 0 and iou[index, best] >= self.min_iou:
                result.append(stored_masks[best])
                continue
            self.unmatched_prompts += 1
            if self.missing == "box":
                result.append(InstanceMask.from_box(prompt, frame.image_shape))
            else:
                result.append(InstanceMask.empty())
        return result


class PrecomputedEmbeddings:
    """Embeddings aligned with each frame's detection rows, from a folder of NNNNNN.npy files or one .npz
    file with arrays named NNNNNN (see the module)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if not (self.path.is_dir() or (self.path.is_file() and self.path.suffix == ".npz")):
            raise InputError(
                f"{self.path}: precomputed embeddings must be a folder of .npy files or one .npz file"
            )
        self.fingerprint = path_fingerprint(self.path)
        self.dimension = 0
        """D of the last embeddings read (0 before any)."""

    def describe(self) -> dict[str, Any]:
        return {"kind": "precomputed", "path": str(self.path.resolve()), "fingerprint": self.fingerprint}

    def _read(self, frame: int) -> tuple[str, np.ndarray]:
        name = frame_stem(frame)
        file = self.path / f"{name}.npy" if self.path.is_dir() else self.path
        if not file.is_file():
            raise InputError(f"{self.path}: no embeddings for frame {frame} ({file.name})")
        try:
            if file.suffix == ".npy":
                return str(file), np.load(file, allow_pickle=False)
            with np.load(file, allow_pickle=False) as data:
                vectors = data[name] if name in data.files else None
        except _UNREADABLE as error:
            raise InputError(f"{file}: cannot read the embeddings of frame {frame} ({error})") from None
        if vectors is None:
            raise InputError(f"{file}: no embeddings for frame {frame} (no array named {name!r})")
        return f"{file}[{name}]", vectors

    def embed(self, frame: FrameContext, boxes: np.ndarray) -> np.ndarray:
        count = as_boxes(boxes).shape[0]
        if count == 0:
            return np.empty((0, self.dimension), np.float32)
        where, vectors = self._read(frame.index)
        if vectors.ndim != 2 or vectors.shape[0] != count:
            raise InputError(
                f"{where}: embeddings of frame {frame.index} have shape {vectors.shape}; "
                f"expected ({count}, D) for its detections"
            )
        if not np.issubdtype(vectors.dtype, np.number) or not np.isfinite(vectors).all():
            raise InputError(
                f"{where}: embeddings of frame {frame.index} contain NaN, infinite or non-numbers"
            )
        self.dimension = int(vectors.shape[1])
        return l2_normalise(vectors.astype(np.float32))
