"""The compiled kernels a run loads before its first frame are the versions the tracker calls: a frame
that reached a kernel with other argument types (a strided view, another dtype) would load a second
version in the middle of the run, and its time would be counted as that frame's."""

from __future__ import annotations

from pathlib import Path

import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, run_sequence
from tracker import cloud_kernels, mask_kernels, voxel_kernels
from tracker.compiled import load_kernels
from tracker.config import GRASPTRACK
from tracker.io.sources import open_sequences

CONFIGS = {
    "paper": GRASPTRACK,
    "iou2d": GRASPTRACK.replace(association="iou2d"),
    "voxel occlusion": GRASPTRACK.replace(occlusion_test="voxel"),
    "box projection, stride 3": GRASPTRACK.replace(projection="box", cloud_stride=3),
    "box-centre principal point": GRASPTRACK.replace(principal_point="box_center"),
    "ocr on the last observed cloud": GRASPTRACK.replace(ocr_track_cloud="last_observed"),
    "mask IoU": GRASPTRACK.replace(association="mask_iou"),
    "mask IoU, stride 2": GRASPTRACK.replace(association="mask_iou", cloud_stride=2),
}


@pytest.mark.parametrize("name", CONFIGS)
def test_the_tracker_calls_only_the_kernels_loaded_up_front(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    assert load_kernels() > 0
    kernels = (cloud_kernels.measure_windows, voxel_kernels.pair_grid_counts, mask_kernels.shared_pixels)
    loaded = {k: list(k.signatures) for k in kernels}
    assert all(len(signatures) == 1 for signatures in loaded.values())
    (sequence,) = open_sequences("demo", frames=12)
    config = CONFIGS[name]
    perception = build_perception(sequence, PerceptionChoice(), config)
    # A sink makes the run traced, which compares clouds for the trace as well as for the decisions.
    request = RunRequest(sequence, config, PerceptionChoice(), sinks=(lambda *_: None,), progress=False)
    outcome = run_sequence(request, perception)
    assert outcome.frames_done == 12
    for kernel, signatures in loaded.items():
        assert kernel.signatures == signatures, f"{kernel.__name__} was called with other argument types"
