"""A cache never changes a result (issue 25, item 1): every depth provider gives the tracker the same maps,
bit for bit, and the tracker the same tracks, whether its perception is computed, cached on the way or
read back from the cache. The 16-bit millimetre cache had turned depth beyond 65.5 m into invalid
pixels, which box-height depth reaches at a narrow field of view (TUD-Campus at --fov 5: 74 of 321
detections without a cloud, HOTA 46.9 against 48.9 without the cache)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tracker.config import preset
from tracker.grasptrack import GraspTracker
from tracker.io.sequence import FrameContext
from tracker.io.sources import open_sequences
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.perception.base import DepthEstimator
from tracker.perception.cache import PerceptionCache, decode_depth, encode_depth
from tracker.perception.depth_priors import BoxHeightDepth, GroundPlaneDepth
from tracker.perception.intrinsics import FovCamera
from tracker.perception.pipeline import Perception
from tracker.perception.precomputed import PrecomputedDepth
from tracker.perception.synthetic import SyntheticPerception
from tracker.perception.synthetic_mono import SyntheticMonoDepth

FRAMES = 6


def test_depth_encoding_keeps_every_float32_bit() -> None:
    values = np.array(
        [[0.0, -0.0, 1e-30, 1.2344, 65.535, 65.6, 1e4], [np.nan, np.inf, -np.inf, -1.0, 255.0, 3e38, 7.1e-3]],
        np.float32,
    )
    decoded = decode_depth(encode_depth(values))
    assert decoded.dtype == np.float32 and decoded.shape == values.shape
    assert decoded.view(np.uint32).tolist() == values.view(np.uint32).tolist()
    # A float64 map is kept as the float32 the tracker reads (FrameInputs holds depth as float32).
    wide = np.array([[1 / 3, 70.123456789]])
    assert decode_depth(encode_depth(wide)).tolist() == wide.astype(np.float32).tolist()


def scenario() -> SyntheticSequence:
    (sequence,) = open_sequences("demo", frames=FRAMES)
    assert isinstance(sequence, SyntheticSequence)
    return sequence


def write_level_camera(path: Path) -> Path:
    """A camera 2 m above the ground looking along world +y; f 500 at the demo's centre."""
    path.write_text(
        "RotationMatrices\n1 0 0\n0 0 -1\n0 1 0\n\nTranslationVectors\n0 2000 0\n\n"
        "IntrinsicMatrix\n500 0 480\n0 500 270\n0 0 1\n"
    )
    return path


def write_npy_depth(folder: Path, sequence: SyntheticSequence) -> Path:
    """Float maps with what a 16-bit cache cannot hold: depth beyond 65.5 m, sub-millimetre steps, holes."""
    folder.mkdir()
    exact = SyntheticPerception.for_sequence(sequence).depth
    for index in range(1, FRAMES + 1):
        depth = exact.estimate(FrameContext(sequence, index), np.empty((0, 5))).astype(np.float64)
        depth = depth * 12.3456789 + 1e-4 * index  # most pixels now lie beyond 65.5 m
        depth[:4, :4] = np.nan
        np.save(folder / f"{index:06d}.npy", depth)
    return folder


def depth_anything(tmp_path: Path) -> DepthEstimator:
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    from tests.helpers.tiny_models import FAST_INPUT, tiny_depth_anything
    from tracker.perception.depth_anything import DepthAnythingV2

    folder = tmp_path / "tiny-depth-anything"
    tiny_depth_anything("metric").save_pretrained(folder)
    return DepthAnythingV2(folder, input_size=FAST_INPUT)


PROVIDERS: dict[str, Callable[[SyntheticSequence, Path], DepthEstimator]] = {
    "synthetic": lambda s, _: SyntheticPerception.for_sequence(s).depth,
    "synthetic-mono": lambda s, _: SyntheticMonoDepth(s, noise=1.0),
    # A 5 degree field of view: people 50-300 px tall are 100-600 m away.
    "box-height": lambda s, _: BoxHeightDepth(FovCamera(5.0)),
    "ground-plane": lambda s, tmp: GroundPlaneDepth.from_file(write_level_camera(tmp / "camera.txt")),
    "precomputed": lambda s, tmp: PrecomputedDepth(write_npy_depth(tmp / "depth", s)),
    "depth-anything": lambda s, tmp: depth_anything(tmp),
}


def perception(
    sequence: SyntheticSequence, depth: DepthEstimator, cache: PerceptionCache | None
) -> Perception:
    providers = SyntheticPerception.for_sequence(sequence)
    return Perception(
        providers.detector, depth, providers.segmenter, providers.embedder, providers.camera, cache
    )


def tracked(frames: Perception, sequence: SyntheticSequence) -> tuple[list[np.ndarray], np.ndarray]:
    """Every frame's depth map, and the tracks the tracker reports over the frames."""
    tracker = GraspTracker(preset("grasptrack"))
    maps, rows = [], []
    for frame in frames.frames(sequence):
        assert frame.depth is not None
        maps.append(frame.depth)
        result = tracker.update(frame.inputs())
        rows.append(np.column_stack([np.full(len(result.tracks), frame.index), result.tracks]))
    return maps, np.concatenate(rows)


@pytest.mark.filterwarnings("ignore:.*NaN or infinite depth pixels")
@pytest.mark.parametrize("name", sorted(PROVIDERS))
def test_cached_and_uncached_perception_give_the_same_depth_and_tracks(tmp_path: Path, name: str) -> None:
    sequence = scenario()
    depth = PROVIDERS[name](sequence, tmp_path)
    cache = PerceptionCache(tmp_path / "cache")
    fresh_maps, fresh_tracks = tracked(perception(sequence, depth, None), sequence)
    filling = perception(sequence, depth, cache)
    filled_maps, filled_tracks = tracked(filling, sequence)
    reading = perception(sequence, depth, cache)
    read_maps, read_tracks = tracked(reading, sequence)
    assert filling.stats["depth"].computed == FRAMES and reading.stats["depth"].cached == FRAMES
    for fresh, filled, read in zip(fresh_maps, filled_maps, read_maps, strict=True):
        assert fresh.dtype == filled.dtype == read.dtype == np.float32
        assert np.array_equal(fresh.view(np.uint32), filled.view(np.uint32))
        assert np.array_equal(fresh.view(np.uint32), read.view(np.uint32))
    assert np.array_equal(fresh_tracks, filled_tracks) and np.array_equal(fresh_tracks, read_tracks)
    if name in ("box-height", "precomputed"):
        assert np.nanmax(fresh_maps[0]) > 65.535  # what the 16-bit cache lost
