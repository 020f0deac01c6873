"""The debug loop: a run with a tracker parameter changed segments only the box prompts that no earlier run
on the same perception asked for; every repeated prompt (the same rounded box on the same frame) is read
from the cache, and the results equal those of a run without the cache."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, run_sequence
from tracker.config import GRASPTRACK
from tracker.io.sequence import FrameContext
from tracker.io.sources import open_sequences
from tracker.masks import InstanceMask
from tracker.perception.pipeline import prompt_boxes


class CountingSegmenter:
    """The same segmenter (same description, so the same cache), recording every box it segments."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.asked: list[tuple[int, tuple[int, ...]]] = []

    def describe(self) -> dict[str, Any]:
        return self.inner.describe()

    def segment(self, frame: FrameContext, boxes: np.ndarray) -> list[InstanceMask]:
        self.asked += [(frame.index, tuple(b)) for b in np.asarray(boxes).astype(np.int64).tolist()]
        return self.inner.segment(frame, boxes)


def run(config, cache: Path | None, counter: list[CountingSegmenter]):
    (sequence,) = open_sequences("crossing", frames=40)
    choice = PerceptionChoice(cache_dir=cache, no_cache=cache is None)
    perception = build_perception(sequence, choice, config)
    perception.segmenter = CountingSegmenter(perception.segmenter)
    counter.append(perception.segmenter)
    request = RunRequest(sequence, config, PerceptionChoice(), progress=False)
    return run_sequence(request, perception), perception


def test_a_changed_parameter_segments_only_unseen_prompts(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    counters: list[CountingSegmenter] = []
    first, _ = run(GRASPTRACK, cache, counters)
    seen = set(counters[0].asked)
    again, perception = run(GRASPTRACK, cache, counters)
    assert counters[1].asked == [] and perception.stats["prompts"].computed == 0  # all from the cache
    np.testing.assert_array_equal(again.results.boxes, first.results.boxes)

    changed_config = GRASPTRACK.replace(det_thresh=0.85, iou_threshold=0.2)
    changed, perception = run(changed_config, cache, counters)
    fresh = counters[2].asked
    assert fresh and not (set(fresh) & seen), "a prompt seen by the first run was segmented again"
    assert perception.stats["prompts"].computed == len(fresh)
    assert perception.stats["prompts"].cached > 0

    # The changed run on cached perception equals the same run computed from scratch.
    uncached, _ = run(changed_config, None, counters)
    np.testing.assert_array_equal(changed.results.boxes, uncached.results.boxes)
    np.testing.assert_array_equal(changed.results.ids, uncached.results.ids)


def test_prompts_are_whole_pixel_boxes() -> None:
    boxes = np.array([[10.4, 20.6, 30.5, 41.49], [3.0, 3.0, 3.2, 3.1]])
    assert prompt_boxes(boxes).tolist() == [[10, 21, 30, 41], [3, 3, 4, 4]]


@pytest.fixture(autouse=True)
def _quiet_cache(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "default-cache"))
