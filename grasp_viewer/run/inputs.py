"""The files a run reads, named for the outputs that must not replace them (outputs.check_apart): the
sequence's own (seqinfo.ini, its ground truth and public detections, its image folder, a video file) and
those the perception flags name (detections, models, precomputed folders and files, a camera file)."""

from __future__ import annotations

from pathlib import Path

from grasp_viewer.run.choices import PerceptionChoice
from tracker.io.mot_sequence import MotSequence
from tracker.io.sequence import Sequence
from tracker.io.video import VideoSequence

PERCEPTION_FILES = {
    "detections": "--detections",
    "detector_model": "--detector-model",
    "depth_model": "--depth-model",
    "depth_dir": "--depth-dir",
    "masks_model": "--masks-model",
    "masks_dir": "--masks-dir",
    "reid_model": "--reid-model",
    "reid_file": "--reid-file",
    "camera_file": "--camera-file",
}
"""PerceptionChoice fields that name files or folders -> their flags."""


def run_inputs(sequence: Sequence, choice: PerceptionChoice) -> dict[Path, str]:
    """Each existing file or folder a run of `sequence` with these perception flags reads -> what it is."""
    inputs: dict[Path, str] = {}
    if isinstance(sequence, MotSequence):
        folder = sequence.folder
        inputs[folder / "seqinfo.ini"] = "the sequence's seqinfo.ini"
        inputs[folder / "gt" / "gt.txt"] = "the sequence's ground truth"
        inputs[sequence.public_detections_file] = "the sequence's public detections"
        inputs[sequence.image_dir] = "the sequence's image folder"
    elif isinstance(sequence, VideoSequence):
        inputs[sequence.path] = "the video"
    for field, flag in PERCEPTION_FILES.items():
        path = getattr(choice, field)
        if path is not None:
            inputs[Path(path)] = f"the {flag} input"
    return {path: what for path, what in inputs.items() if path.exists()}
