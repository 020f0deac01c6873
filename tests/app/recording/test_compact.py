"""The default `compact` recording (recording.compact): masks at the display width under a scale transform,
read back at full size; display clouds of every k-th point, with the voxels of the whole cloud; every
other entity as in `full`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from grasp_viewer.recording.compact import TRACK_POINTS, display_cloud, points_per_track
from grasp_viewer.recording.layout import MASKS
from grasp_viewer.recording.reader import Recording, open_recording
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.walkers import TracedRun, traced_run


@pytest.fixture(scope="module")
def run() -> TracedRun:
    return traced_run(frames=8)


def record(run: TracedRun, path: Path, mode: str, width: int, height: int) -> Recording:
    sequence = dataclasses.replace(run.sequence, width=width, height=height)
    config = run.config.to_dict()
    with RecordingWriter(path, sequence=sequence, config=config, camera=run.camera, mode=mode) as writer:
        for frame in run.frames:
            writer.log_frame(frame.index, frame.result.trace, masks=frame.inputs.masks)
    return open_recording(path)


@pytest.fixture(scope="module")
def at_1080p(run: TracedRun, tmp_path_factory: pytest.TempPathFactory) -> tuple[Recording, Recording]:
    folder = tmp_path_factory.mktemp("compact")
    return (
        record(run, folder / "compact.rrd", "compact", 1920, 1080),
        record(run, folder / "full.rrd", "full", 1920, 1080),
    )


def test_masks_are_stored_at_the_display_width_and_read_at_full_size(
    at_1080p: tuple[Recording, Recording],
) -> None:
    compact, full = at_1080p
    assert compact.properties.mode == "compact" and full.properties.mode == "full"
    for frame in compact.frames:
        whole = full.masks(frame)
        assert whole.shape == (1080, 1920) and (whole > 0).any()
        expected = np.repeat(np.repeat(whole[::2, ::2], 2, axis=0), 2, axis=1)
        np.testing.assert_array_equal(compact.masks(frame), expected)
    # The viewer draws the half-size masks at full size through a static scale on their entity.
    stream = rr.chunk.RrdReader(compact.path).store().stream()
    chunks = list(stream.filter(content=MASKS, is_static=True, components="Transform3D:scale"))
    (scale,) = [
        c.to_record_batch().column("Transform3D:scale")[0].values.flatten().to_pylist() for c in chunks
    ]
    assert scale == [2.0, 2.0, 1.0]


def test_clouds_are_display_clouds_and_voxels_those_of_the_whole_cloud(
    run: TracedRun, at_1080p: tuple[Recording, Recording]
) -> None:
    compact, full = at_1080p
    decimated = 0
    for frame in run.frames:
        tracks = frame.result.trace.tracks
        for track in tracks:
            shown = compact.points(frame.index, track.track_id)
            np.testing.assert_array_equal(shown, display_cloud(track.cloud, points_per_track(len(tracks))))
            np.testing.assert_array_equal(full.points(frame.index, track.track_id), track.cloud)
            assert shown.shape[0] <= TRACK_POINTS
            decimated += shown.shape[0] < track.cloud.shape[0]
            np.testing.assert_array_equal(
                compact.voxels(frame.index, track.track_id), full.voxels(frame.index, track.track_id)
            )
    assert decimated  # the walkers' clouds (~2,600 points) are larger than a display cloud


def test_everything_else_is_as_in_full(run: TracedRun, at_1080p: tuple[Recording, Recording]) -> None:
    compact, full = at_1080p
    assert compact.results() and len(compact.results()) == len(full.results())
    for frame in run.frames:
        a, b = compact.trace(frame.index), full.trace(frame.index)
        assert [t.track_id for t in a.tracks] == [t.track_id for t in b.tracks]
        for stage_a, stage_b in zip(a.stages, b.stages, strict=True):
            for cue, values in stage_b.cues.items():
                np.testing.assert_array_equal(stage_a.cues[cue], values)


def test_narrow_images_keep_every_mask_pixel(run: TracedRun, tmp_path: Path) -> None:
    compact = record(run, tmp_path / "narrow.rrd", "compact", run.sequence.width, run.sequence.height)
    full = record(run, tmp_path / "narrow-full.rrd", "full", run.sequence.width, run.sequence.height)
    frame = int(compact.frames[-1])
    np.testing.assert_array_equal(compact.masks(frame), full.masks(frame))
