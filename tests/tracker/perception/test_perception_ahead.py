"""Perceiving a sequence of image files ahead (two frames side by side while the tracker works on the
current one) gives the frames of perceiving it in line, through the cache too, and a broken frame still
fails on that frame."""

from __future__ import annotations

import threading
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
from tracker.perception.cache import PerceptionCache
from tracker.perception.depth_priors import BoxHeightDepth
from tracker.perception.detection_file import DetectionFileDetector
from tracker.perception.grabcut import GrabCutSegmenter
from tracker.perception.intrinsics import FovCamera
from tracker.perception.pipeline import AHEAD_FRAMES, Perception
from tracker.perception.workers import WORKERS_ENV


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    (synthetic,) = open_sequences("crossing", frames=16)
    return export_mot_folder(synthetic, tmp_path_factory.mktemp("export"))


def perception(folder: Path, cache: PerceptionCache | None = None) -> Perception:
    camera = FovCamera(60.0)
    return Perception(
        DetectionFileDetector(folder / "det" / "det.txt"),
        depth=BoxHeightDepth(camera),
        segmenter=GrabCutSegmenter(),
        camera=camera,
        cache=cache,
    )


def tracked(perceiver: Perception, sequence: MotSequence, ahead: bool) -> tuple[list, list]:
    tracker = GraspTracker(GRASPTRACK.replace(appearance=False))
    frames, tracks = [], []
    for frame in perceiver.frames(sequence, ahead=ahead):
        frames.append(frame)
        tracks.append(tracker.update(frame.inputs()).tracks)
    return frames, tracks


def assert_same_runs(run: tuple[list, list], reference: tuple[list, list]) -> None:
    (frames, tracks), (reference_frames, reference_tracks) = run, reference
    assert [f.index for f in frames] == [f.index for f in reference_frames] == list(range(1, 17))
    for a, b in zip(frames, reference_frames, strict=True):
        np.testing.assert_array_equal(a.detections, b.detections)
        np.testing.assert_array_equal(a.depth, b.depth)
        assert [(m.x0, m.y0, m.bitmap.tobytes()) for m in a.masks] == [
            (m.x0, m.y0, m.bitmap.tobytes()) for m in b.masks
        ]
    for a, b in zip(tracks, reference_tracks, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("workers", [1, 2])
def test_ahead_gives_the_frames_and_the_tracks_of_in_line(
    folder: Path, workers: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(WORKERS_ENV, str(workers))
    sequence = MotSequence(folder)
    assert_same_runs(
        tracked(perception(folder), sequence, True), tracked(perception(folder), sequence, False)
    )


def test_ahead_through_the_cache_gives_the_frames_of_in_line(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Frames perceived side by side share each component's cache: the first run fills it (frames stored
    out of order across chunks), the second reads every frame back, and both equal a run in line through
    a cache of its own (cached values are the stored encoding's: depth in millimetres)."""
    monkeypatch.setenv(WORKERS_ENV, "2")
    sequence = MotSequence(folder)
    reference = tracked(perception(folder, PerceptionCache(tmp_path / "in-line")), sequence, False)
    for run in ("fills", "reads"):
        perceiver = perception(folder, PerceptionCache(tmp_path / "cache"))
        assert_same_runs(tracked(perceiver, sequence, True), reference)
        for name in ("depth", "masks"):
            stats = perceiver.stats[name]
            assert (stats.computed, stats.cached) == ((16, 0) if run == "fills" else (0, 16)), (run, name)


class Concurrency:
    """Wraps a detector; counts the frames being perceived at once. Frames 2 and 3 meet at a barrier:
    perceived one at a time, frame 2 would wait for frame 3 in vain and break it."""

    cheap = True

    def __init__(self, inner: DetectionFileDetector, meet: bool) -> None:
        self.inner = inner
        self.meet = meet
        self.barrier = threading.Barrier(2, timeout=10)
        self.lock = threading.Lock()
        self.now = self.most = 0

    def describe(self) -> dict:
        return self.inner.describe()

    def check_sequence(self, info) -> None:
        self.inner.check_sequence(info)

    def detect(self, frame: FrameContext) -> np.ndarray:
        with self.lock:
            self.now += 1
            self.most = max(self.most, self.now)
        try:
            if self.meet and frame.index in (2, 3):
                self.barrier.wait()
            return self.inner.detect(frame)
        finally:
            with self.lock:
                self.now -= 1


@pytest.mark.parametrize(("workers", "side_by_side"), [(1, 1), (2, 2), (8, AHEAD_FRAMES)])
def test_frames_ahead_are_perceived_side_by_side_up_to_the_limit(
    folder: Path, workers: int, side_by_side: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two frames at once beside the one the tracker holds with two workers, AHEAD_FRAMES at most, one
    with one worker (the single-core baseline perceives one frame at a time)."""
    assert AHEAD_FRAMES >= 2
    monkeypatch.setenv(WORKERS_ENV, str(workers))
    perceiver = perception(folder)
    perceiver.detector = counting = Concurrency(perceiver.detector, meet=side_by_side >= 2)
    indices = [frame.index for frame in perceiver.frames(MotSequence(folder), ahead=True)]
    assert indices == list(range(1, 17))
    assert counting.most == side_by_side and not counting.barrier.broken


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
