"""A MOTChallenge sequence folder (MOT15/16/17/20, DanceTrack) and benchmark split folders.

Layout: `seqinfo.ini`, `img1/000001.jpg...`, optionally `det/det.txt` and `gt/gt.txt`, and (as an
exported scenario has them) `depth/`, `masks/` and `camera.txt`. Images are read
on demand and checked: against seqinfo.ini's size, and a JPEG for its end marker (libjpeg decodes a
truncated file with only a warning). image_fingerprints() says cheaply, by size and modification time,
whether frames changed since a cache was written. A split folder's sequences must have distinct names.
"""

from __future__ import annotations

import os
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import (
    GroundTruth,
    SequenceInfo,
    read_ground_truth,
    read_seqinfo,
)


class MotSequence:
    """One MOTChallenge sequence folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        seqinfo = self.folder / "seqinfo.ini"
        if not seqinfo.is_file():
            raise InputError(f"{self.folder}: not a MOTChallenge sequence (no seqinfo.ini)")
        self.info: SequenceInfo = read_seqinfo(seqinfo)
        self.source = str(self.folder)
        self._check_length_against_images()

    def _check_length_against_images(self) -> None:
        """InputError when the images end before the last frame seqinfo.ini names: the length is wrong,
        and a run would fail there (or, reading no images, track empty frames to the end). A sequence
        without images (a detections file and no recording read none) has only MAX_SEQUENCE_FRAMES."""
        if not self.image_dir.is_dir() or self.image_path(self.info.length).is_file():
            return
        ext = self.info.image_ext
        last = max((int(p.stem) for p in self.image_dir.glob(f"*{ext}") if p.stem.isdigit()), default=0)
        if last:
            raise InputError(
                f"{self.folder / 'seqinfo.ini'}: seqLength={self.info.length}, but the last image in "
                f"{self.info.image_dir}/ is {last:06d}{ext}; correct seqLength"
            )

    @property
    def image_dir(self) -> Path:
        return self.folder / self.info.image_dir

    def image_path(self, frame: int) -> Path:
        return self.image_dir / f"{frame:06d}{self.info.image_ext}"

    def image(self, frame: int) -> np.ndarray:
        if not 1 <= frame <= self.info.length:
            raise InputError(f"{self.folder}: frame {frame} is outside 1..{self.info.length}")
        if not self.image_dir.is_dir():
            raise InputError(f"{self.folder}: image folder {self.info.image_dir}/ is missing")
        path = self.image_path(frame)
        if not path.is_file():
            raise InputError(f"{path}: image of frame {frame} is missing")
        try:
            data = path.read_bytes()
        except OSError as error:
            raise InputError(f"{path}: cannot read the image of frame {frame} ({error.strerror})") from None
        if not data:
            raise InputError(f"{path}: the image of frame {frame} is empty (0 bytes)")
        if is_truncated_jpeg(data):
            raise InputError(f"{path}: the JPEG of frame {frame} is truncated (no end marker)")
        try:
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        except cv2.error:
            bgr = None  # OpenCV refuses some damaged headers with an exception, others with None
        if bgr is None:
            raise InputError(f"{path}: cannot decode the image of frame {frame}")
        height, width = bgr.shape[:2]
        if (width, height) != (self.info.width, self.info.height):
            raise InputError(
                f"{path}: image is {width}x{height} but seqinfo.ini says {self.info.width}x{self.info.height}"
            )
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def describe(self) -> dict[str, Any]:
        # The folder itself, however it was named (relative to some directory, absolute, through a link),
        # so that one folder has one perception cache.
        return {"source": str(self.folder.resolve())}

    def image_fingerprints(self) -> list[str]:
        """Per frame 1..length, `size:mtime_ns` of its image file ("missing" when absent).

        A stat per frame (a few microseconds), not a hash of the pixels: it notices a file replaced or
        rewritten in place, and costs nothing next to decoding one image. Same-size content written
        with its old modification time restored (`touch -r`) is not noticed."""
        # os.stat on one string per frame: Path joins cost three times the stat itself.
        base, ext = os.fspath(self.image_dir), self.info.image_ext
        fingerprints = []
        for frame in range(1, self.info.length + 1):
            try:
                status = os.stat(f"{base}/{frame:06d}{ext}")  # noqa: PTH116
            except OSError:
                fingerprints.append("missing")
                continue
            fingerprints.append(f"{status.st_size}:{status.st_mtime_ns}")
        return fingerprints

    @cached_property
    def ground_truth(self) -> GroundTruth | None:
        path = self.folder / "gt" / "gt.txt"
        return read_ground_truth(path) if path.is_file() else None

    @property
    def public_detections_file(self) -> Path:
        return self.folder / "det" / "det.txt"

    def own_file(self, name: str) -> Path | None:
        """A perception input the folder holds beside the MOTChallenge layout, or None: `depth/` and
        `masks/` (per-frame maps) and `camera.txt` (a UCMCTrack camera file), as `scenarios export`
        writes them; `--depth`, `--masks` and `--camera` auto use them."""
        path = self.folder / name
        return path if (path.is_file() if "." in name else path.is_dir()) else None

    @property
    def camera(self) -> Camera | None:
        return None


def is_truncated_jpeg(data: bytes) -> bool:
    """Whether `data` is a JPEG whose last scan has no end-of-image marker after it (checked before
    decoding, which libjpeg would do with only a warning on stderr).

    Marker bytes cannot occur inside entropy-coded data, so the end marker must follow the last
    start-of-scan; an embedded thumbnail's markers come before the main image's scan. A file without
    any scan is not called truncated here: decoding rejects it."""
    if not data.startswith(b"\xff\xd8"):
        return False
    last_scan = data.rfind(b"\xff\xda")
    return last_scan >= 0 and data.find(b"\xff\xd9", last_scan) < 0


def is_mot_sequence(path: Path) -> bool:
    return (Path(path) / "seqinfo.ini").is_file()


def open_split(folder: Path) -> list[MotSequence]:
    """The sequences of a benchmark split folder (children with a seqinfo.ini), sorted by folder name.

    Hidden folders are skipped (a killed export or copy leaves them); two sequences with one name are
    refused, since their outputs would overwrite each other."""
    folder = Path(folder)
    children = (
        sorted(
            p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".") and is_mot_sequence(p)
        )
        if folder.is_dir()
        else []
    )
    if not children:
        raise InputError(f"{folder}: neither a sequence (seqinfo.ini) nor a split folder of sequences")
    sequences = [MotSequence(child) for child in children]
    first_with: dict[str, MotSequence] = {}
    for sequence in sequences:
        other = first_with.setdefault(sequence.info.name, sequence)
        if other is not sequence:
            raise InputError(
                f"{folder}: {other.folder.name}/ and {sequence.folder.name}/ both have name="
                f"{sequence.info.name} in seqinfo.ini; sequence names must differ (they name the outputs)"
            )
    return sequences
