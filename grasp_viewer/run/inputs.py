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
    "detections": ("--detections", "file"),
    "detector_model": ("--detector-model", "file"),
    "depth_model": ("--depth-model", "either"),
    "depth_dir": ("--depth-dir", "folder"),
    "masks_model": ("--masks-model", "either"),
    "masks_dir": ("--masks-dir", "folder"),
    "reid_model": ("--reid-model", "file"),
    "reid_file": ("--reid-file", "either"),
    "camera_file": ("--camera-file", "file"),
}
"""PerceptionChoice fields that name inputs -> their flags and what they name (a folder covers what is in
it). One that is not what its flag needs is left to the provider, which says so."""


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
    for field, (flag, kind) in PERCEPTION_FILES.items():
        path = getattr(choice, field)
        if path is not None and (kind == "either" or Path(path).is_file() == (kind == "file")):
            inputs[Path(path)] = f"the {flag} input"
    return {path: what for path, what in inputs.items() if path.exists()}
