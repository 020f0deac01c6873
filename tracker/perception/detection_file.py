"""Detections read from a MOTChallenge det file (`--detector file`): public or precomputed detections.

Any column variant `read_detections` accepts (5, 7 or 10 columns); a malformed line is an InputError
naming the file and line, raised when the provider is built, before any frame runs. Against the
sequence (check_sequence, before its first frame): a box that cannot be real in its image is an
InputError naming the line, and detections beyond its last frame are said once (InputWarning).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputWarning
from tracker.io.mot import Detections, SequenceInfo, read_detections
from tracker.io.sequence import FrameContext
from tracker.perception.onnx_models import file_sha256


class DetectionFileDetector:
    """Per-frame rows of a det file, in file order.

    path: the det.txt file.
    min_score: keep rows with score >= min_score (None keeps every row). Scores are the file's own:
        MOT15 ACF scores run from about -0.2 to 122, Faster R-CNN ones from 0.5 to 1.
    """

    cheap = True
    """Reading the file is faster than reading a cache of it: the perception cache skips this detector."""

    def __init__(self, path: Path, *, min_score: float | None = None) -> None:
        self.path = Path(path)
        self.detections: Detections = read_detections(self.path)
        self.sha256 = file_sha256(self.path)
        self.min_score = None if min_score is None else float(min_score)
        self._noted_beyond = False

    def check_sequence(self, info: SequenceInfo) -> None:
        """InputError for a box that cannot be real in info's image; a warning, once, for rows beyond it."""
        self.detections.check_in_image(info.width, info.height)
        note = self.detections.beyond(info.length)
        if note is not None and not self._noted_beyond:
            self._noted_beyond = True
            warnings.warn(note, InputWarning, stacklevel=3)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "file",
            "path": str(self.path.resolve()),
            "sha256": self.sha256,
            "min_score": self.min_score,
        }

    def detect(self, frame: FrameContext) -> np.ndarray:
        rows = self.detections.frame(frame.index)
        if self.min_score is not None:
            rows = rows[rows[:, 4] >= self.min_score]
        return rows.copy()
