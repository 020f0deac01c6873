"""The voxel edge of a frame (tracker.voxel_edge): an explicit voxel_size as it is; the paper's 0.4 for
relative depth; for metres voxel_footprint_px pixels at the median depth of the frame's objects, so the
same scene at another resolution gets the same pixel footprint; a frame without object depth keeps the
previous edge."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.scenes import CAMERA, Walker, frame_inputs
from tracker.config import GRASPTRACK
from tracker.frame import FrameInputs
from tracker.geometry import Camera
from tracker.grasptrack import GraspTracker
from tracker.voxel_edge import frame_voxel_edge

DEPTHS = np.array([4.0, 8.0, 10.0, np.nan])  # an object without valid depth does not count


def test_an_explicit_edge_is_used_as_it_is_in_either_unit() -> None:
    config = GRASPTRACK.replace(voxel_size=0.05)
    for unit in ("m", "relative255"):
        assert frame_voxel_edge(config, unit, CAMERA, DEPTHS, None) == 0.05


def test_relative_depth_keeps_the_papers_edge() -> None:
    assert frame_voxel_edge(GRASPTRACK, "relative255", CAMERA, DEPTHS * 20, None) == 0.4


def test_metric_edge_spans_the_footprint_at_the_median_object_depth() -> None:
    config = GRASPTRACK.replace(voxel_footprint_px=4.0)
    assert frame_voxel_edge(config, "m", CAMERA, DEPTHS, None) == pytest.approx(4.0 * 8.0 / CAMERA.fx)
    # Twice the resolution of the same view (twice the focal length): half the edge, the same pixels.
    sharper = Camera(2 * CAMERA.fx, 2 * CAMERA.fy, 2 * CAMERA.cx, 2 * CAMERA.cy)
    assert frame_voxel_edge(config, "m", sharper, DEPTHS, None) == pytest.approx(2.0 * 8.0 / CAMERA.fx)


def test_a_frame_without_object_depth_keeps_the_previous_edge() -> None:
    none = np.array([np.nan, 0.0])
    assert frame_voxel_edge(GRASPTRACK, "m", CAMERA, none, 0.031) == 0.031
    assert frame_voxel_edge(GRASPTRACK, "m", CAMERA, none, None) == 0.2  # the first frame: the unit's


def test_the_tracker_traces_each_frames_edge_as_the_objects_approach() -> None:
    walkers = [Walker(40, 60, 40, 100, 9.0, 2.0, depth_rate_m=-0.2), Walker(200, 50, 50, 120, 9.0, -2.0)]
    tracker = GraspTracker(GRASPTRACK, trace=True)
    edges = []
    for frame in range(5):
        inputs = frame_inputs(walkers, frame)
        result = tracker.update(inputs)
        median = np.median([w.depth(frame) for w in walkers])
        assert result.voxel_size == result.trace.voxel_size
        assert result.voxel_size == pytest.approx(
            GRASPTRACK.voxel_footprint_px * median / CAMERA.fx, rel=1e-6
        )
        edges.append(result.voxel_size)
    assert edges == sorted(edges, reverse=True) and edges[0] > edges[-1]
    # A frame whose detection has no valid depth keeps the edge of the frame before.
    inputs = frame_inputs(walkers, 5)
    holes = FrameInputs(
        inputs.detections,
        np.full_like(inputs.depth, np.nan),
        "m",
        inputs.masks,
        inputs.embeddings,
        inputs.camera,
        inputs.segment_boxes,
    )
    assert tracker.update(holes).voxel_size == edges[-1]
