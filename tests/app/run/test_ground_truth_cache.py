"""A scenario's ground truth through the perception cache: rendered once, then read, the same values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from tests.helpers.cli import run_cli
from tracker.config import GRASPTRACK
from tracker.errors import InputWarning
from tracker.io.synthetic import load_scenario
from tracker.io.synthetic.render import FrameAnnotations, Renderer
from tracker.io.synthetic.sequence import SyntheticSequence


def geometry_renders(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The frames rendered without shading (ground truth's renders) from now on, in order."""
    rendered: list[int] = []
    render = Renderer.render

    def counted(self: Renderer, frame: int, shade: bool = True):
        if not shade:
            rendered.append(frame)
        return render(self, frame, shade)

    monkeypatch.setattr(Renderer, "render", counted)
    return rendered


def assert_same_ground_truth(a: SyntheticSequence, b: SyntheticSequence) -> None:
    gt_a, gt_b = a.ground_truth, b.ground_truth
    for field in ("frames", "ids", "boxes", "consider", "classes", "visibility"):
        assert np.array_equal(getattr(gt_a, field), getattr(gt_b, field)), field
        assert getattr(gt_a, field).dtype == getattr(gt_b, field).dtype, field
    for frame in range(1, a.info.length + 1):
        x, y = a.annotations(frame), b.annotations(frame)
        for field in ("ids", "boxes", "visibility", "visible_pixels", "covered_pixels"):
            assert np.array_equal(getattr(x, field), getattr(y, field)), (frame, field)
            assert getattr(x, field).dtype == getattr(y, field).dtype, (frame, field)


def test_annotations_survive_their_rows_exactly() -> None:
    annotations = load_scenario("crowd", frames=3).annotations(2)
    again = FrameAnnotations.from_rows(annotations.as_rows())
    for field in ("ids", "boxes", "visibility", "visible_pixels", "covered_pixels"):
        assert np.array_equal(getattr(again, field), getattr(annotations, field)), field
        assert getattr(again, field).dtype == getattr(annotations, field).dtype, field
    empty = FrameAnnotations.from_rows(np.empty((0, 8)))
    assert empty.ids.shape == (0,) and empty.boxes.shape == (0, 4)


def test_a_second_sequence_reads_the_ground_truth_without_rendering(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    choice = PerceptionChoice(cache_dir=tmp_path / "cache")
    uncached = load_scenario("demo", frames=12)
    rendered = geometry_renders(monkeypatch)
    first = load_scenario("demo", frames=12)
    build_perception(first, choice, GRASPTRACK)
    assert_same_ground_truth(first, uncached)
    assert rendered[-12:] == list(range(1, 13))  # the cached sequence rendered each frame once
    del rendered[:]
    second = load_scenario("demo", frames=12)
    build_perception(second, choice, GRASPTRACK)
    assert_same_ground_truth(second, uncached)
    assert rendered == [], "the ground truth was rendered again with the cache holding it"
    # Another length is another sequence (its identity): rendered, not mixed with the 12 frames.
    other = load_scenario("demo", frames=8)
    build_perception(other, choice, GRASPTRACK)
    assert other.ground_truth.frames.max() == 8 and rendered == list(range(1, 9))


def test_no_cache_keeps_the_ground_truth_in_memory_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    choice = PerceptionChoice(cache_dir=tmp_path / "cache", no_cache=True)
    rendered = geometry_renders(monkeypatch)
    for _ in range(2):
        sequence = load_scenario("demo", frames=5)
        build_perception(sequence, choice, GRASPTRACK)
        assert sequence.ground_truth.frames.max() == 5
    assert rendered == [1, 2, 3, 4, 5] * 2
    assert not (tmp_path / "cache").exists()


def test_a_damaged_ground_truth_chunk_is_rendered_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    choice = PerceptionChoice(cache_dir=tmp_path / "cache")
    first = load_scenario("demo", frames=6)
    build_perception(first, choice, GRASPTRACK)
    expected = first.ground_truth
    (chunk,) = (tmp_path / "cache").glob("demo-*/annotations-*/chunk-*.npz")
    chunk.write_bytes(chunk.read_bytes()[:40])
    rendered = geometry_renders(monkeypatch)
    again = load_scenario("demo", frames=6)
    build_perception(again, choice, GRASPTRACK)
    with pytest.warns(InputWarning, match="damaged cache chunk"):
        gt = again.ground_truth
    assert rendered == list(range(1, 7))
    assert np.array_equal(gt.boxes, expected.boxes) and np.array_equal(gt.visibility, expected.visibility)


def test_a_second_run_of_a_scenario_renders_no_ground_truth(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    args = ("run", "crowd", "--frames", "6", "--record", "off", "--out", tmp_path, "--no-progress")
    code, first, err = run_cli(capsys, *args)
    assert code == 0, err
    rendered = geometry_renders(monkeypatch)
    code, second, err = run_cli(capsys, *args)
    assert code == 0, err
    assert rendered == [], "the second run rendered its ground truth again"
    table = [line for line in first.splitlines() if "COMBINED_SEQ" in line]
    assert table and table == [line for line in second.splitlines() if "COMBINED_SEQ" in line]
