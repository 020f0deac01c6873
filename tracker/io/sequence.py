"""Sequence: the frames of one video with what is known about them (size, rate, GT, camera).

Sources are MOTChallenge folders, video files and synthetic scenarios; they all present this
interface, indexed by 1-based frame number. Images are read lazily: a run on a detections file with
recording off never touches them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from tracker.io.mot import GroundTruth, SequenceInfo

if TYPE_CHECKING:
    from tracker.geometry import Camera


@runtime_checkable
class Sequence(Protocol):
    info: SequenceInfo
    """Name, length (frames 1..length), image size and frame rate."""
    source: str
    """Where it comes from: a folder, a video file, or `scenario:<name>`."""

    def image(self, frame: int) -> np.ndarray:
        """The RGB uint8 (H, W, 3) image of a frame; raises InputError naming the file and frame."""
        ...

    def describe(self) -> dict[str, Any]:
        """What identifies the sequence's content beyond its source, name and size (a scenario's seed
        and scene); perception caches key on it. A sequence read from files gives their resolved path
        as "source" (it replaces the source as named)."""
        ...

    def image_fingerprints(self) -> list[str] | None:
        """One cheap fingerprint per frame 1..length of the file it is read from (size and modification
        time), so that caches notice images changed in place; None where frames are not files."""
        ...

    @property
    def ground_truth(self) -> GroundTruth | None:
        """MOT ground truth when the sequence has it."""
        ...

    @property
    def public_detections_file(self) -> Path | None:
        """Where the sequence keeps the detections shipped with it (a MOTChallenge folder's det/det.txt),
        named even when the file is missing so that `--detector public` can say so; None for sources
        that ship none (a video; a scenario, whose detections come from its own provider)."""
        ...

    @property
    def camera(self) -> Camera | None:
        """Known intrinsics (synthetic scenes, camera files found beside the sequence), else None."""
        ...


@dataclass
class FrameContext:
    """One frame as perception providers see it: its index and its image, read at first use."""

    sequence: Sequence
    index: int
    _image: np.ndarray | None = field(default=None, repr=False)

    @property
    def image(self) -> np.ndarray:
        if self._image is None:
            self._image = self.sequence.image(self.index)
        return self._image

    @property
    def image_shape(self) -> tuple[int, int]:
        return (self.sequence.info.height, self.sequence.info.width)
