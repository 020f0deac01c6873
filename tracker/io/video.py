"""A video file as a sequence (OpenCV). Frames are numbered from 1 and read forward, decoded once each.

Random access into compressed video is slow and, for some codecs, inexact, so frames are read in order
and the most recent ones kept; asking for an earlier frame than the cache holds reopens the file. Frames
perceived side by side ask for their images from several threads at once: the one capture reads under
a lock, so a thread asking for frame t + 2 decodes t + 1 on the way and keeps it for the other.
"""

from __future__ import annotations

import math
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import GroundTruth, SequenceInfo
from tracker.io.names import check_sequence_name

# FFmpeg's own log lines ("moov atom not found") would come before the one line that says what is wrong
# with the file; read when OpenCV opens its first video. Set the variable to see them.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg"}
FRAMES_KEPT = 8
"""Decoded frames kept in memory: providers of one frame read it several times, never far back."""


class VideoSequence:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{self.path}: video file does not exist")
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            raise InputError(f"{self.path}: OpenCV cannot open this video")
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        length = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        rate = float(capture.get(cv2.CAP_PROP_FPS))
        rate = rate if math.isfinite(rate) and rate > 0 else 25.0  # containers without a rate say 0
        capture.release()
        if width <= 0 or height <= 0 or length <= 0:
            raise InputError(
                f"{self.path}: video reports no frames or no size ({width}x{height}, {length} frames)"
            )
        self.info = SequenceInfo(
            name=check_sequence_name(self.path.stem, str(self.path)),
            length=length,
            width=width,
            height=height,
            frame_rate=rate,
        )
        self.source = str(self.path)
        self._capture: cv2.VideoCapture | None = None
        self._next_frame = 1
        self._recent: OrderedDict[int, np.ndarray] = OrderedDict()
        self._reading = threading.Lock()

    def describe(self) -> dict[str, Any]:
        # The file itself, however it was named, so that one video has one perception cache.
        return {"source": str(self.path.resolve())}

    def image_fingerprints(self) -> list[str]:
        """The video file's size and modification time for every frame: a video replaced in place
        invalidates all of its cached frames."""
        status = self.path.stat()
        return [f"{status.st_size}:{status.st_mtime_ns}"] * self.info.length

    def image(self, frame: int) -> np.ndarray:
        if not 1 <= frame <= self.info.length:
            raise InputError(f"{self.path}: frame {frame} is outside 1..{self.info.length}")
        with self._reading:
            if frame in self._recent:
                return self._recent[frame]
            if self._capture is None or frame < self._next_frame:
                self._reopen()
            assert self._capture is not None
            while self._next_frame <= frame:
                ok, bgr = self._capture.read()
                if not ok:
                    raise InputError(f"{self.path}: cannot decode frame {self._next_frame}")
                self._remember(self._next_frame, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                self._next_frame += 1
            return self._recent[frame]

    def _reopen(self) -> None:
        if self._capture is not None:
            self._capture.release()
        self._capture = cv2.VideoCapture(str(self.path))
        self._next_frame = 1
        self._recent.clear()

    def _remember(self, frame: int, rgb: np.ndarray) -> None:
        self._recent[frame] = rgb
        while len(self._recent) > FRAMES_KEPT:
            self._recent.popitem(last=False)

    @property
    def ground_truth(self) -> GroundTruth | None:
        return None

    @property
    def public_detections_file(self) -> None:
        return None

    @property
    def camera(self) -> Camera | None:
        return None
