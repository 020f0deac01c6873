"""The cost matrices as pictures (cue_pictures.py, picture_writer.py, the blueprint's 2D views): fixed
colour ranges per cue, the axes labelled with track ids and detection rows, the values written in the
cells, matches and gate rejections framed, and nothing stale on a frame that has none."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from grasp_viewer.recording import cue_pictures
from grasp_viewer.recording.blueprint import default_blueprint
from grasp_viewer.recording.cue_pictures import cue_range, heat, stage_picture, value_labels
from grasp_viewer.recording.layout import PICTURE, association_path
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.walkers import TracedRun, traced_run
from tracker.config import GRASPTRACK
from tracker.trace import StageTrace


@pytest.fixture(scope="module")
def run() -> TracedRun:
    return traced_run(frames=20)


def stage(matches: list[tuple[int, int]], rejected: list[tuple[int, int]]) -> StageTrace:
    iou = np.array([[0.9, 0.1, 0.0], [0.0, 0.5, 0.25]])
    return StageTrace(
        name="high",
        det_rows=np.array([0, 3]),
        track_ids=np.array([4, 7, 9]),
        cues={"iou2d": iou, "direction": np.array([[0.1, -0.1, 0.0], [0.05, 0.0, -0.05]])},
        geometric_cue="iou2d",
        gate=iou >= 0.3,
        shortcut=False,
        matches=np.array(matches, np.int64).reshape(-1, 2),
        rejected=np.array(rejected, np.int64).reshape(-1, 2),
    )


def test_each_cue_has_a_fixed_range_from_the_config() -> None:
    config = GRASPTRACK.to_dict()
    assert cue_range("iou2d", config) == cue_range("voxel_iou", config) == (0.0, 1.0)
    assert cue_range("direction", config) == pytest.approx((-0.1, 0.1))  # inertia 0.2
    assert cue_range("appearance", config) == (-1.0, 1.0)
    assert cue_range("total", config) == pytest.approx((-0.1, 1.1 + 2.2 + 1.7))
    assert cue_range("total", {**config, "appearance": False}) == pytest.approx((-0.1, 1.1))


def test_a_colour_means_the_same_value_whatever_the_matrix() -> None:
    one = heat(np.array([[0.0, 0.5, 1.0]]), "iou2d", (0.0, 1.0))
    other = heat(np.array([[1.0], [0.5], [2.0]]), "iou2d", (0.0, 1.0))
    assert one.shape == (2, 4, 3) and other.shape == (4, 2, 3)
    assert (one[0] == cue_pictures.HEADER_COLOUR).all() and (one[:, 0] == cue_pictures.HEADER_COLOUR).all()
    assert (one[1, 3] == other[1, 1]).all() and (one[1, 2] == other[2, 1]).all()
    assert (other[3, 1] == one[1, 3]).all()  # above the range: the top colour
    signed = heat(np.array([[-0.1, 0.0, 0.1]]), "direction", (-0.1, 0.1))
    assert signed[1, 2].min() > 200  # 0 is (almost) white on the diverging scale
    assert signed[1, 1, 2] > signed[1, 1, 0] and signed[1, 3, 0] > signed[1, 3, 2]  # blue below, red above


def test_the_picture_names_its_axes_and_frames_the_decisions() -> None:
    picture = stage_picture(stage(matches=[(0, 4)], rejected=[(3, 9)]))
    assert picture.axis_labels.tolist() == ["t4", "t7", "t9", "d0", "d3"]
    np.testing.assert_array_equal(picture.axis_positions[:3], [[1.5, 0.5], [2.5, 0.5], [3.5, 0.5]])
    np.testing.assert_array_equal(picture.axis_positions[3:], [[0.5, 1.5], [0.5, 2.5]])
    np.testing.assert_array_equal(picture.matched, [[1.5, 1.5]])  # detection 0, track 4
    np.testing.assert_array_equal(picture.rejected, [[3.5, 2.5]])  # detection 3, track 9
    centres, texts = value_labels(stage([], []).cues["iou2d"], picture.below_gate)
    assert texts.tolist() == ["0.90", "0.10·", "0.00·", "0.00·", "0.50", "0.25·"]
    np.testing.assert_array_equal(centres[4], [2.5, 2.5])
    assert value_labels(np.zeros((31, 30)), np.zeros((31, 30), bool)) is None  # too many to write


def picture_rows(path: Path, entity: str) -> dict[int, dict[str, list]]:
    """frame -> component -> value, of an entity's temporal rows (a Clear is {'Clear': ...})."""
    rows: dict[int, dict[str, list]] = {}
    for chunk in rr.chunk.RrdReader(path).stream().filter(content=entity, is_static=False):
        batch = chunk.to_record_batch()
        for i, frame in enumerate(batch.column("frame").to_pylist()):
            for name in batch.schema.names:
                if ":" in name:
                    rows.setdefault(frame, {})[name] = batch.column(name)[i].as_py()
    return rows


def test_the_recording_holds_every_stages_pictures(run: TracedRun, tmp_path: Path) -> None:
    path = tmp_path / "pictures.rrd"
    config = run.config.to_dict()
    with RecordingWriter(path, sequence=run.sequence, config=config, camera=run.camera, mode="light") as rec:
        for frame in run.frames:
            rec.log_frame(frame.index, frame.result.trace)
    root = association_path("high", PICTURE)
    axes = picture_rows(path, f"{root}/axes")
    heats = picture_rows(path, f"{root}/iou2d/heat")
    matched = picture_rows(path, f"{root}/matched")
    values = picture_rows(path, f"{root}/iou2d/values")
    seen_matches = 0
    for frame in run.frames:
        high = frame.result.trace.stage("high")
        if high is None or not high.det_rows.size or not high.track_ids.size:
            continue
        picture = stage_picture(high)
        assert axes[frame.index]["Points2D:labels"] == picture.axis_labels.tolist()
        expected = heat(high.cues["iou2d"], "iou2d", (0.0, 1.0))
        stored = np.array(heats[frame.index]["Image:buffer"], np.uint8).reshape(expected.shape)
        np.testing.assert_array_equal(stored, expected)
        texts = value_labels(high.cues["iou2d"], picture.below_gate)[1]
        assert values[frame.index]["Points2D:labels"] == texts.tolist()
        if picture.matched.size:
            seen_matches += 1
            np.testing.assert_allclose(matched[frame.index]["Boxes2D:centers"], picture.matched)
            assert len(matched[frame.index]["Boxes2D:half_sizes"]) == len(picture.matched)
        else:
            assert "Clear:is_recursive" in matched[frame.index]  # no stale frame from the last one
    assert seen_matches
    # The tensors keep their values, with the cue's fixed range for a tensor view.
    static = (
        rr.chunk.RrdReader(path)
        .stream()
        .filter(content=association_path("high", "iou2d"), is_static=True, components="Tensor:value_range")
    )
    assert [c.to_record_batch().column("Tensor:value_range")[0].as_py() for c in static] == [[[0.0, 1.0]]]


def test_the_layout_shows_each_cue_as_a_labelled_picture_named_with_its_range() -> None:
    blueprint = default_blueprint(with_images=False, config=GRASPTRACK.to_dict())
    names = [view.name for view in _views(blueprint)]
    assert "high · iou2d (0 to 1)" in names and "high · direction (-0.1 to 0.1)" in names
    assert "high · total (-0.1 to 5)" in names and "high · numbers" in names


def _views(container: object) -> list:
    found = []
    for child in getattr(container, "contents", None) or [getattr(container, "root_container", None)]:
        if child is None:
            continue
        if isinstance(child, rr.blueprint.View):
            found.append(child)
        else:
            found += _views(child)
    return found
