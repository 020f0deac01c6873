"""The perception cache: encodings, chunked atomic writes, resume, invalidation; the pipeline on top."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tracker.errors import InputError, InputWarning
from tracker.io.mot import SequenceInfo
from tracker.masks import InstanceMask
from tracker.perception.cache import PerceptionCache
from tracker.perception.pipeline import Perception


class CountingSequence:
    """A tiny sequence (no images needed) for pipeline tests."""

    def __init__(self, length: int = 20) -> None:
        self.info = SequenceInfo("tiny", length, 32, 24, 25.0)
        self.source = "memory:tiny"
        self.ground_truth = None
        self.public_detections = None
        self.camera = None

    def image(self, frame: int) -> np.ndarray:
        raise AssertionError("no provider here reads images")

    def describe(self) -> dict[str, Any]:
        return {}

    def image_fingerprints(self) -> None:
        return None


class CountingDetector:
    cheap = False

    def __init__(self) -> None:
        self.calls = 0

    def describe(self) -> dict[str, Any]:
        return {"kind": "counting"}

    def check_sequence(self, info: object) -> None:
        """Any sequence."""

    def detect(self, frame) -> np.ndarray:
        self.calls += 1
        if frame.index % 5 == 0:
            return np.empty((0, 5))
        x = float(frame.index)
        return np.array([[x, 2.0, x + 6.0, 14.0, 0.9], [1.0, 1.0, 5.0, 9.0, 0.7]])


class CountingDepth:
    unit = "m"
    uses_detections = False

    def __init__(self) -> None:
        self.calls = 0

    def describe(self) -> dict[str, Any]:
        return {"kind": "ramp"}

    def estimate(self, frame, detections) -> np.ndarray:
        self.calls += 1
        depth = np.linspace(1.0, 9.0, 24 * 32, dtype=np.float32).reshape(24, 32) + frame.index
        depth[0, 0] = np.nan
        return depth


class CountingMasks:
    def __init__(self) -> None:
        self.calls = 0

    def describe(self) -> dict[str, Any]:
        return {"kind": "boxes"}

    def segment(self, frame, boxes) -> list[InstanceMask]:
        self.calls += 1
        return [InstanceMask.from_box(b, (24, 32)) for b in boxes]


class CountingEmbedder:
    def __init__(self) -> None:
        self.calls = 0

    def describe(self) -> dict[str, Any]:
        return {"kind": "ones"}

    def embed(self, frame, boxes) -> np.ndarray:
        self.calls += 1
        return np.tile(np.array([0.6, 0.8], np.float32), (len(boxes), 1))


def perception(root: Path, recompute: bool = False) -> tuple[Perception, list[Any]]:
    providers = [CountingDetector(), CountingDepth(), CountingMasks(), CountingEmbedder()]
    cache = PerceptionCache(root, recompute=recompute)
    return Perception(*providers, cache=cache), providers


def collect(p: Perception, sequence: CountingSequence, last: int | None = None) -> list[Any]:
    return [(f.detections, f.depth, f.masks, f.embeddings) for f in p.frames(sequence, last=last)]


def same(a: list[Any], b: list[Any]) -> bool:
    for (d1, z1, m1, e1), (d2, z2, m2, e2) in zip(a, b, strict=True):
        if not (np.array_equal(d1, d2) and np.array_equal(z1, z2, equal_nan=True) and np.array_equal(e1, e2)):
            return False
        if [(m.x0, m.y0, m.bitmap.tobytes()) for m in m1] != [(m.x0, m.y0, m.bitmap.tobytes()) for m in m2]:
            return False
    return True


def test_second_pass_reads_everything_from_the_cache(tmp_path: Path) -> None:
    sequence = CountingSequence()
    first, providers = perception(tmp_path)
    fresh = collect(first, sequence)
    assert [p.calls for p in providers] == [20, 20, 20, 20]
    second, again = perception(tmp_path)
    cached = collect(second, sequence)
    assert [p.calls for p in again] == [0, 0, 0, 0]
    assert same(fresh, cached)
    assert second.stats["depth"].cached == 20 and second.stats["depth"].computed == 0


def test_interrupted_run_resumes_from_completed_chunks(tmp_path: Path) -> None:
    sequence = CountingSequence(length=20)
    partial, _ = perception(tmp_path)
    collect(partial, sequence, last=11)  # depth chunks of 8: 1-8 and, as the run ends at 11, 9-11
    resumed, providers = perception(tmp_path)
    collect(resumed, sequence)
    assert providers[1].calls == 9  # depth computed for 12..20 only
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_consumer_that_stops_early_keeps_every_computed_frame(tmp_path: Path) -> None:
    sequence = CountingSequence(length=20)
    frames = perception(tmp_path)[0].frames(sequence)
    for _ in range(5):
        next(frames)
    frames.close()  # what Ctrl-C in the tracker loop does to the generator
    resumed, providers = perception(tmp_path)
    collect(resumed, sequence)
    assert providers[1].calls == 15


def test_other_settings_never_reuse_a_cache(tmp_path: Path) -> None:
    sequence = CountingSequence()
    collect(perception(tmp_path)[0], sequence)
    changed, providers = perception(tmp_path)
    providers[0].describe = lambda: {"kind": "counting", "threshold": 0.2}  # type: ignore[method-assign]
    changed.detector = providers[0]
    collect(changed, sequence)
    # New detector settings: detections, masks and embeddings depend on them; depth does not.
    assert providers[0].calls == 20 and providers[2].calls == 20 and providers[3].calls == 20
    assert providers[1].calls == 0


def test_recompute_and_corrupt_chunks(tmp_path: Path) -> None:
    sequence = CountingSequence()
    collect(perception(tmp_path)[0], sequence)
    forced, providers = perception(tmp_path, recompute=True)
    collect(forced, sequence)
    assert providers[1].calls == 20
    for chunk in tmp_path.rglob("depth-*/chunk-000001.npz"):
        chunk.write_bytes(b"not an npz")
    again, providers = perception(tmp_path)
    with pytest.warns(InputWarning, match="damaged cache chunk"):
        collect(again, sequence)
    assert providers[1].calls == 8  # the unreadable chunk is recomputed, the others are read


def test_provider_output_is_checked(tmp_path: Path) -> None:
    sequence = CountingSequence(length=3)
    p, providers = perception(tmp_path)
    providers[1].estimate = lambda frame, dets: np.zeros((10, 10), np.float32)  # type: ignore[method-assign]
    with pytest.raises(InputError, match=r"memory:tiny: frame 1: depth map is 10x10, image is 32x24"):
        collect(p, sequence)


def test_reading_in_order_keeps_a_chunk_or_two_in_memory_whatever_the_length(tmp_path: Path) -> None:
    from tracker.perception.cache import CHUNK_FRAMES, ComponentCache

    length = 5 * CHUNK_FRAMES["depth"]
    maps = {f: np.full((4, 6), float(f), np.float32) for f in range(1, length + 1)}
    writer = ComponentCache(tmp_path / "depth", {"kind": "test"}, "depth")
    for frame in range(1, length + 1):
        writer.get(frame, lambda frame=frame: maps[frame], length)
    reader = ComponentCache(tmp_path / "depth", {"kind": "test"}, "depth")
    held = []
    for frame in range(1, length + 1):
        np.testing.assert_allclose(reader.get(frame, lambda: pytest.fail("cached"), length), maps[frame])
        held.append(len(reader._loaded))
    assert max(held) == 1 and reader.hits == length
    # A frame behind is read back from its file, not lost.
    np.testing.assert_allclose(reader.peek(1), maps[1])


def test_a_frame_computed_while_another_chunk_is_read_is_kept(tmp_path: Path) -> None:
    """Frames perceived side by side: frame 3 is computed while frame 5's lookup reads the next chunk,
    which lets go of the first (it held nothing unsaved then). Frame 3 must land in the chunk that is
    kept, and be written: storing it into the dropped copy would lose it (and flush would fail)."""
    import threading

    from tracker.perception.cache import CHUNK_FRAMES, ComponentCache

    chunk = CHUNK_FRAMES["depth"]
    length = 2 * chunk
    maps = {f: np.full((2, 3), float(f), np.float32) for f in range(1, length + 1)}
    folder = tmp_path / "depth"
    filled = ComponentCache(folder, {"kind": "test"}, "depth")
    for frame in (1, 2):  # an interrupted run: the first chunk holds frames 1 and 2
        filled.get(frame, lambda frame=frame: maps[frame], length)
    filled.flush()

    cache = ComponentCache(folder, {"kind": "test"}, "depth")
    computing, read = threading.Event(), threading.Event()

    def compute_frame_3() -> np.ndarray:
        computing.set()
        assert read.wait(10), "the other lookup never ran"
        return maps[3]

    thread = threading.Thread(target=lambda: cache.get(3, compute_frame_3, length))
    thread.start()
    assert computing.wait(10)
    next_start = chunk + 1
    np.testing.assert_allclose(cache.get(next_start, lambda: maps[next_start], length), maps[next_start])
    assert 1 not in cache._loaded  # the first chunk was let go while frame 3 was computed
    read.set()
    thread.join()
    cache.flush()

    reread = ComponentCache(folder, {"kind": "test"}, "depth")
    for frame in (1, 2, 3, next_start):
        np.testing.assert_allclose(reread.get(frame, lambda: pytest.fail("not kept"), length), maps[frame])


def test_frames_got_by_many_threads_at_once_are_each_computed_once_and_kept(tmp_path: Path) -> None:
    from concurrent.futures import ThreadPoolExecutor

    from tracker.perception.cache import CHUNK_FRAMES, ComponentCache

    length = 4 * CHUNK_FRAMES["depth"] + 3
    maps = {f: np.full((2, 3), float(f), np.float32) for f in range(1, length + 1)}
    computed: list[int] = []
    cache = ComponentCache(tmp_path / "depth", {"kind": "test"}, "depth")

    def get(frame: int) -> np.ndarray:
        return cache.get(frame, lambda: computed.append(frame) or maps[frame], length)

    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(get, range(1, length + 1)))
    cache.flush()
    assert sorted(computed) == list(range(1, length + 1)) and cache.misses == length
    for frame, value in zip(range(1, length + 1), got, strict=True):
        np.testing.assert_allclose(value, maps[frame])
    reread = ComponentCache(tmp_path / "depth", {"kind": "test"}, "depth")
    for frame in range(1, length + 1):
        np.testing.assert_allclose(reread.get(frame, lambda: pytest.fail("not kept"), length), maps[frame])
