"""What a run's recording shows at one frame (the image, depth, masks, detections and the run's track
ids), for the report's crops and cards; RecordedFrames reads such views from the runs' recordings."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from grasp_viewer.recording.reader import Recording
from tracker.decisions import decisions

VIEWS_KEPT = 8
"""Frame views (image, depth, masks) a RecordedFrames keeps at once."""


@dataclass(frozen=True)
class FrameView:
    """What one run's recording shows at one frame."""

    rgb: np.ndarray | None
    """(H, W, 3) uint8, None when the recording holds no images."""
    depth: np.ndarray | None
    """(H, W) float32 in the recording's depth unit, NaN where invalid."""
    masks: np.ndarray | None
    """(H, W) uint16 track ids (0 background, UNMATCHED_DETECTION_ID for unmatched detections)."""
    boxes: np.ndarray
    """(N, 4) detections x1, y1, x2, y2 (the same rows in every run)."""
    track_ids: np.ndarray
    """(N,) the track this run gave each detection, -1 for none."""
    depth_unit: str = "m"


class FrameSource(Protocol):
    """Where the report takes a run's frames from (RecordedFrames: the runs' recordings)."""

    def view(self, run: str, frame: int) -> FrameView | None:
        """The frame as the run recorded it, None when the recording does not hold that frame."""
        ...


class RecordedFrames:
    """The report's FrameSource: each run's frames as its recording holds them.

    The last few views are kept (a switch's card shows the same frames several times); keeping every
    view would hold images, depth and masks of every switch's frames at once (GBs at 1080p).
    """

    def __init__(self, recordings: dict[str, Recording], kept: int = VIEWS_KEPT) -> None:
        self.recordings = recordings
        self.kept = kept
        self._views: OrderedDict[tuple[str, int], FrameView | None] = OrderedDict()

    def view(self, run: str, frame: int) -> FrameView | None:
        key = (run, frame)
        if key in self._views:
            self._views.move_to_end(key)
        else:
            self._views[key] = self._read(self.recordings[run], frame)
            while len(self._views) > self.kept:
                self._views.popitem(last=False)
        return self._views[key]

    @staticmethod
    def _read(recording: Recording, frame: int) -> FrameView | None:
        trace = recording.trace(frame)
        if trace is None:
            return None
        rgb = recording.rgb(frame)
        return FrameView(
            rgb=rgb,
            depth=None if rgb is None else recording.depth(frame),
            masks=None if rgb is None else recording.masks(frame),
            boxes=trace.detections.boxes[:, :4],
            track_ids=decisions(trace).track_ids,
            depth_unit=recording.properties.depth_unit,
        )
