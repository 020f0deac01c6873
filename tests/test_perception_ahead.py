"""Perceiving a sequence of image files one frame ahead (while the tracker works on the current one) gives
the frames of perceiving it in line, and a broken frame still fails on that frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracker.config import GRASPTRACK
from tracker.errors import InputError
from tracker.grasptrack import GraspTracker
from tracker.io.mot_sequence import MotSequence
from tracker.io.sequence import FrameContext
from tracker.io.sources import open_sequences
from tracker.io.synthetic.export import export_mot_folder
from tracker.perception.depth_priors import BoxHeightDepth
from tracker.perception.detection_file import DetectionFileDetector
from tracker.perception.grabcut import GrabCutSegmenter
from tracker.perception.intrinsics import FovCamera
from tracker.perception.pipeline import Perception


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    (synthetic,) = open_sequences("crossing", frames=16)
    return export_mot_folder(synthetic, tmp_path_factory.mktemp("export"))


def perception(folder: Path) -> Perception:
    camera = FovCamera(60.0)
    return Perception(
        DetectionFileDetector(folder / "det" / "det.txt"),
        depth=BoxHeightDepth(camera),
        segmenter=GrabCutSegmenter(),
        camera=camera,
    )


def test_ahead_gives_the_frames_and_the_tracks_of_in_line(folder: Path) -> None:
    sequence = MotSequence(folder)
    runs = []
    for ahead in (False, True):
        tracker = GraspTracker(GRASPTRACK.replace(appearance=False))
        frames, tracks = [], []
        for frame in perception(folder).frames(sequence, ahead=ahead):
            frames.append(frame)
            tracks.append(tracker.update(frame.inputs()).tracks)
        runs.append((frames, tracks))
    (inline, inline_tracks), (ahead, ahead_tracks) = runs
    assert [f.index for f in ahead] == [f.index for f in inline] == list(range(1, 17))
    for a, b in zip(ahead, inline, strict=True):
        np.testing.assert_array_equal(a.detections, b.detections)
        np.testing.assert_array_equal(a.depth, b.depth)
        assert [(m.x0, m.y0, m.bitmap.tobytes()) for m in a.masks] == [
            (m.x0, m.y0, m.bitmap.tobytes()) for m in b.masks
        ]
    for a, b in zip(ahead_tracks, inline_tracks, strict=True):
        np.testing.assert_array_equal(a, b)


class FailsOnFrame:
    """A detections file whose frame 6 cannot be read."""

    cheap = True

    def __init__(self, inner: DetectionFileDetector) -> None:
        self.inner = inner

    def describe(self) -> dict:
        return self.inner.describe()

    def check_sequence(self, info) -> None:
        self.inner.check_sequence(info)

    def detect(self, frame: FrameContext) -> np.ndarray:
        if frame.index == 6:
            raise InputError("frame 6: broken")
        return self.inner.detect(frame)


def test_a_broken_frame_fails_when_it_is_reached(folder: Path) -> None:
    broken = perception(folder)
    broken.detector = FailsOnFrame(broken.detector)
    seen = []
    with pytest.raises(InputError, match="frame 6: broken"):
        for frame in broken.frames(MotSequence(folder), ahead=True):
            seen.append(frame.index)
    assert seen == [1, 2, 3, 4, 5]
