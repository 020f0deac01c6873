"""Perception cache: per sequence and provider configuration, chunked, atomic, resumable.

Each component (detections, depth, masks, embeddings) of a sequence lives in its own folder named by
a hash of everything that determines it: the sequence's identity, the provider's `describe()`, and
the keys of the components it depends on (masks and embeddings depend on the detections); a synthetic
scenario's ground truth annotations are kept the same way, as rows of numbers. The folder
holds `manifest.json` (the unhashed description, checked on every open so that a cache from other
settings is never used) and `chunk-<first frame>.npz` files written through a temporary file and a
rename; an interrupted run keeps the chunks it completed and resumes from there.

The folder names are made from the sequence's name but never trusted to it: only letters, digits,
`.`, `_` and `-` are kept, so nothing is written outside the cache root. The manifest also keeps each
frame's image fingerprint (size and modification time, see MotSequence.image_fingerprints): frames
whose images changed since they were cached have their chunks dropped and recomputed, and
`changed_frames` says which. A chunk that cannot be read (truncated, bad CRC, not a zip) is removed
and recomputed with an InputWarning saying so.

Encodings are exact for what the tracker reads, so a cache never changes a result: depth as the float32
the tracker reads (FrameInputs holds depth as float32), every value kept as it is (NaN, infinities,
depths beyond any range: which pixels are valid is the tracker's rule, not the cache's), stored as its
four byte planes, which deflate a third smaller than the interleaved floats; masks as bit-packed crops;
detections and annotations as float64, embeddings as float32 (the pipeline hands the tracker the same
dtypes whether or not a cache is used). Every consumer sees the decoded values.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputError, InputWarning
from tracker.io.atomic import atomic_file, remove_stale_temporaries
from tracker.masks import InstanceMask

CACHE_VERSION = 3
"""Bumped whenever an encoding or the manifest changes, so old caches are recomputed rather than misread
(2: the manifest keeps image fingerprints; 3: depth is stored exactly as float32, where 16-bit
millimetres had turned depth beyond 65.5 m into invalid pixels)."""

_ZIP_MAGIC = b"PK\x03\x04"
"""How every .npz chunk starts."""

CHUNK_FRAMES = {
    "detections": 256,
    "masks": 32,
    "embeddings": 128,
    "depth": 8,
    "prompts": 32,
    "annotations": 256,
}
"""Frames per chunk: small for depth maps (memory), large for small arrays (fewer files)."""


def default_cache_root() -> Path:
    base = os.environ.get("GRASP_CACHE_DIR")
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "grasp-viewer" / "perception"


def settings_key(description: dict[str, Any]) -> str:
    """A short stable hash of a JSON-serialisable description."""
    text = json.dumps(description, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


# --- encodings ------------------------------------------------------------------------------------
def encode_depth(depth: np.ndarray) -> np.ndarray:
    """(H, W) depth as the tracker reads it (float32) in its four byte planes, (4, H, W) uint8: lossless.

    Planes apart, the sign-and-exponent bytes of a smooth map are long runs that deflate well, where
    interleaved floats break every run every four bytes."""
    floats = np.ascontiguousarray(depth, dtype="<f4")
    return np.ascontiguousarray(np.moveaxis(floats.view(np.uint8).reshape(*floats.shape, 4), -1, 0))


def decode_depth(planes: np.ndarray) -> np.ndarray:
    """encode_depth's (4, H, W) byte planes back to the (H, W) float32 map, bit for bit."""
    interleaved = np.ascontiguousarray(np.moveaxis(planes, 0, -1))
    return interleaved.view("<f4")[..., 0].astype(np.float32)


def _pack_masks(masks: list[list[InstanceMask]]) -> dict[str, np.ndarray]:
    flat = [m for frame in masks for m in frame]
    geometry = np.array([[m.x0, m.y0, *m.bitmap.shape] for m in flat], dtype=np.int64).reshape(-1, 4)
    packed = [np.packbits(m.bitmap.ravel()) for m in flat]
    sizes = np.array([p.size for p in packed], dtype=np.int64)
    return {
        "counts": np.array([len(f) for f in masks], dtype=np.int64),
        "geometry": geometry,
        "offsets": np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        "bits": np.concatenate(packed) if packed else np.empty(0, np.uint8),
    }


def _unpack_masks(data: dict[str, np.ndarray]) -> list[list[InstanceMask]]:
    frames, index = [], 0
    for count in data["counts"]:
        masks = []
        for _ in range(int(count)):
            x0, y0, h, w = (int(v) for v in data["geometry"][index])
            start, stop = data["offsets"][index], data["offsets"][index + 1]
            bits = np.unpackbits(data["bits"][start:stop], count=h * w).astype(bool)
            masks.append(InstanceMask(x0, y0, bits.reshape(h, w)))
            index += 1
        frames.append(masks)
    return frames


def _pack_ragged(arrays: list[np.ndarray], dtype: type) -> dict[str, np.ndarray]:
    """Row-stacked (n_i, width) arrays; a frame with no rows keeps the width of the others."""
    width = max((a.shape[1] for a in arrays if a.ndim == 2), default=0)
    return {
        "counts": np.array([a.shape[0] for a in arrays], dtype=np.int64),
        "values": np.concatenate([a.reshape(a.shape[0], width) for a in arrays]).astype(dtype)
        if arrays
        else np.empty((0, width), dtype),
    }


def _unpack_ragged(data: dict[str, np.ndarray]) -> list[np.ndarray]:
    bounds = np.concatenate([[0], np.cumsum(data["counts"])])
    return [data["values"][bounds[i] : bounds[i + 1]] for i in range(len(data["counts"]))]


@dataclass(frozen=True)
class _Codec:
    pack: Callable[[list[Any]], dict[str, np.ndarray]]
    unpack: Callable[[dict[str, np.ndarray]], list[Any]]


def _pack_prompts(frames: list[tuple[np.ndarray, list[InstanceMask]]]) -> dict[str, np.ndarray]:
    """Per frame: the integer prompt boxes (K, 4) and their masks."""
    packed = _pack_masks([masks for _, masks in frames])
    packed["boxes"] = (
        np.concatenate([boxes for boxes, _ in frames]).astype(np.int32).reshape(-1, 4)
        if frames
        else np.empty((0, 4), np.int32)
    )
    return packed


def _unpack_prompts(data: dict[str, np.ndarray]) -> list[tuple[np.ndarray, list[InstanceMask]]]:
    masks = _unpack_masks(data)
    bounds = np.concatenate([[0], np.cumsum(data["counts"])])
    return [(data["boxes"][bounds[i] : bounds[i + 1]], masks[i]) for i in range(len(masks))]


def _codec(component: str) -> _Codec:
    if component == "depth":
        return _Codec(
            lambda maps: {"depth": np.stack([encode_depth(d) for d in maps])},
            lambda data: [decode_depth(planes) for planes in data["depth"]],
        )
    if component == "masks":
        return _Codec(_pack_masks, _unpack_masks)
    if component == "prompts":
        return _Codec(_pack_prompts, _unpack_prompts)
    dtype = np.float64 if component in ("detections", "annotations") else np.float32
    return _Codec(lambda arrays: _pack_ragged(arrays, dtype), _unpack_ragged)


class ComponentCache:
    """The cached values of one component of one sequence, frame by frame, in chunks."""

    def __init__(
        self,
        folder: Path,
        description: dict[str, Any],
        component: str,
        *,
        recompute: bool = False,
        fingerprints: list[str] | None = None,
    ) -> None:
        """fingerprints: per frame 1..length, what identifies its image now (None: not known)."""
        self.folder = folder
        self.component = component
        self.chunk_frames = CHUNK_FRAMES[component]
        self.codec = _codec(component)
        self._loaded: dict[int, dict[int, Any]] = {}
        self._unsaved: set[int] = set()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0
        self.changed_frames: list[int] = []
        """Frames whose images changed since they were cached (their chunks are recomputed)."""
        manifest = folder / "manifest.json"
        expected = {"cache_version": CACHE_VERSION, "component": component, "description": description}
        expected = json.loads(json.dumps(expected, default=str))
        found = None if recompute else _read_json(manifest)
        stale = not isinstance(found, dict) or {k: found.get(k) for k in expected} != expected
        try:
            if stale and folder.exists():
                for old in folder.glob("chunk-*.npz"):
                    old.unlink()
            elif not stale and fingerprints is not None:
                changed = _changed_frames(found.get("frames"), fingerprints)
                cached = {s for s in map(self._chunk_start, changed) if self._chunk_path(s).is_file()}
                self.changed_frames = [f for f in changed if self._chunk_start(f) in cached]
                for start in sorted(cached):
                    self._chunk_path(start).unlink()
            folder.mkdir(parents=True, exist_ok=True)
            remove_stale_temporaries(folder)
            if stale or found.get("frames") != fingerprints:
                with atomic_file(manifest, text=True) as out:
                    out.write(json.dumps({**expected, "frames": fingerprints}, sort_keys=True, indent=1))
        except OSError as error:
            raise _unwritable(folder, error) from None

    def _chunk_start(self, frame: int) -> int:
        return (frame - 1) // self.chunk_frames * self.chunk_frames + 1

    def _chunk_path(self, start: int) -> Path:
        return self.folder / f"chunk-{start:06d}.npz"

    def get(self, frame: int, compute: Callable[[], Any], last_frame: int) -> Any:
        """The cached value of a frame, or compute it, remember it, and write its chunk once complete.

        Threads may get different frames at once (frames perceived side by side): the chunks are read
        and written under the lock, and `compute` runs outside it."""
        start = self._chunk_start(frame)
        with self._lock:
            chunk = self._chunk(start)
            if frame in chunk:
                self.hits += 1
                return chunk[frame]
            self.misses += 1
        # Round-trip through the encoding so fresh and cached values are the same values.
        value = self.codec.unpack(self.codec.pack([compute()]))[0]
        with self._lock:
            # Read again: another frame's chunk may have let this one go meanwhile (it held no new frame).
            chunk = self._chunk(start)
            chunk[frame] = value
            self._unsaved.add(start)
            expected = range(start, min(start + self.chunk_frames, last_frame + 1))
            if all(f in chunk for f in expected):
                self._write_chunk(start, chunk)
        return value

    def peek(self, frame: int) -> Any | None:
        """The cached value of a frame, or None (nothing is computed)."""
        with self._lock:
            return self._chunk(self._chunk_start(frame)).get(frame)

    def put(self, frame: int, value: Any) -> None:
        """Set a frame's value (for values that grow, like prompt answers); chunks behind it are saved."""
        start = self._chunk_start(frame)
        with self._lock:
            self._chunk(start)[frame] = value
            self._unsaved.add(start)
            for behind in sorted(s for s in self._unsaved if s < start):
                self._write_chunk(behind, self._loaded[behind])

    def _chunk(self, start: int) -> dict[int, Any]:
        """The chunk starting at `start`, read on first use. A run reads frames in order, so reading a
        chunk lets go of the saved ones behind it: memory holds a chunk or two, whatever the length."""
        if start not in self._loaded:
            self._loaded[start] = self._read_chunk(start)
            self._forget_behind(start)
        return self._loaded[start]

    def _forget_behind(self, start: int) -> None:
        for old in [s for s in self._loaded if s < start and s not in self._unsaved]:
            del self._loaded[old]

    def flush(self) -> None:
        """Write every chunk that holds unsaved frames, complete or not (an interrupted run keeps them)."""
        with self._lock:
            for start in sorted(self._unsaved):
                self._write_chunk(start, self._loaded[start])

    def _read_chunk(self, start: int) -> dict[int, Any]:
        path = self._chunk_path(start)
        if not path.is_file():
            return {}
        try:
            # Our handle, not np.load(path): numpy leaks its own when the zip is truncated.
            with path.open("rb") as handle:
                if handle.read(len(_ZIP_MAGIC)) != _ZIP_MAGIC:
                    raise ValueError("not a zip archive")  # np.load would try it as a pickle
                handle.seek(0)
                with np.load(handle) as data:
                    arrays = {k: data[k] for k in data.files}
            frames = arrays.pop("frames").tolist()
            return dict(zip(frames, self.codec.unpack(arrays), strict=True))
        except KeyboardInterrupt:
            raise
        except Exception as error:  # any way a file can be damaged: zip, CRC, npy header, arrays
            last = start + self.chunk_frames - 1
            warnings.warn(
                f"{path}: damaged cache chunk ({_one_line(error)}); recomputing {self.component} of frames "
                f"{start}..{last}",
                InputWarning,
                stacklevel=2,
            )
            path.unlink(missing_ok=True)
            return {}

    def _write_chunk(self, start: int, chunk: dict[int, Any]) -> None:
        frames = sorted(chunk)
        arrays = self.codec.pack([chunk[f] for f in frames])
        arrays["frames"] = np.array(frames, dtype=np.int64)
        try:
            with atomic_file(self._chunk_path(start)) as out:
                np.savez_compressed(out, **arrays)
        except OSError as error:
            raise _unwritable(self.folder, error) from None
        self._unsaved.discard(start)
        self._forget_behind(start)


def _changed_frames(cached: Any, current: list[str]) -> list[int]:
    """1-based frames whose fingerprint differs from the cached one (all of them if none was cached)."""
    if not isinstance(cached, list):
        return list(range(1, len(current) + 1))
    return [
        frame for frame, now in enumerate(current, start=1) if frame > len(cached) or cached[frame - 1] != now
    ]


def _unwritable(folder: Path, error: OSError) -> InputError:
    return InputError(
        f"{folder}: cannot write the perception cache ({error.strerror or error}); set GRASP_CACHE_DIR to a "
        "writable folder or run without the cache"
    )


def _one_line(error: Exception) -> str:
    return " ".join(f"{type(error).__name__}: {error}".split())


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


_UNSAFE_IN_FOLDER_NAME = re.compile(r"[^A-Za-z0-9._-]+")


def folder_name(name: str) -> str:
    """A sequence name as a cache folder name: only letters, digits, `.`, `_`, `-`; no leading dot.

    Lossy on purpose: the identity hash beside it tells sequences apart, this part is for people."""
    safe = _UNSAFE_IN_FOLDER_NAME.sub("_", name).lstrip(".")[:64]
    return safe or "sequence"


class PerceptionCache:
    """Where the components of every sequence are cached: root/<sequence>-<key>/<component>-<key>/."""

    def __init__(self, root: Path | None = None, recompute: bool = False) -> None:
        self.root = Path(root) if root is not None else default_cache_root()
        self.recompute = recompute

    def component(
        self,
        sequence_identity: dict[str, Any],
        component: str,
        description: dict[str, Any],
        fingerprints: list[str] | None = None,
    ) -> ComponentCache:
        name = folder_name(str(sequence_identity.get("name", "sequence")))
        sequence_folder = self.root / f"{name}-{settings_key(sequence_identity)}"
        folder = sequence_folder / f"{component}-{settings_key(description)}"
        full = {"sequence": sequence_identity, **description}
        return ComponentCache(
            folder,
            full,
            component,
            recompute=self.recompute,
            fingerprints=fingerprints,
        )
