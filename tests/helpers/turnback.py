"""The turnback scene for the diff, report and diff-CLI tests: two people meet and turn back, which fools
2D IoU (the KF's predictions run on past each other) in a way depth can tell apart. Each association's
run is traced once per test session and can be recorded as `grasp-viewer run` records it."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from grasp_viewer.triage.compare import compare_runs, gt_detections
from grasp_viewer.triage.model import DiffReport, RunDigest
from grasp_viewer.triage.switch_causes import explain_switches
from tests.helpers.scenes import CAMERA, HEIGHT, WIDTH, frame_inputs, render
from tracker.config import GRASPTRACK, TrackerConfig
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.io.mot import GroundTruth, SequenceInfo, TrackResults
from tracker.metrics import IdSwitchEvent, id_switch_events
from tracker.trace import FrameTrace

SCENE_FRAMES = 50
SCENE_CONFIG = GRASPTRACK.replace(appearance=False, voxel_size=0.4, ocr_prompt_excludes_matched=False)
"""The paper preset without ReID, whose synthetic embeddings would make identities trivial here, with
0.4 m voxels, and OCR taking a prompted mask as it is: the voxel run then makes switches of its own
(frame 32, where OCR compares with the mask of the other walker, who stands in the last observed box).
With the default OCR rule that mask is left out and both runs switch at frame 30 alike."""
MIN_VISIBLE = 0.3
"""A person shows less than this fraction of their box: the detector misses them."""
INFO = SequenceInfo(name="turnback", length=SCENE_FRAMES, width=WIDTH, height=HEIGHT, frame_rate=30.0)
RUNS = ("iou2d", "voxel")


@dataclass(frozen=True)
class TurningWalker:
    """A rectangle walking at vx px/frame that turns back at frame `turn` (duck-types scenes.Walker)."""

    x1: float
    y1: float
    width: float
    height: float
    depth_m: float
    vx: float
    turn: int

    def box(self, frame: int) -> np.ndarray:
        t = frame if frame <= self.turn else 2 * self.turn - frame
        x1 = self.x1 + self.vx * t
        return np.array([x1, self.y1, x1 + self.width, self.y1 + self.height])

    def depth(self, frame: int) -> float:
        return self.depth_m


WALKERS = [
    TurningWalker(20, 100, 40, 90, 4.0, 4.0, 28),
    TurningWalker(240, 80, 50, 120, 9.0, -4.0, 28),
]
"""They meet near frame 28, 5 m apart in depth, the far one larger (visible around the near one)."""


@dataclass
class SceneFrame:
    index: int
    inputs: FrameInputs
    image: np.ndarray
    trace: FrameTrace


@dataclass
class SceneRun:
    name: str
    config: TrackerConfig
    frames: list[SceneFrame]
    results: TrackResults
    switches: list[IdSwitchEvent]

    def digest(self) -> RunDigest:
        digest = RunDigest(self.name, self.config.to_dict(), switches=self.switches)
        for frame in self.frames:
            digest.add(frame.index, frame.trace)
        return digest


def scene_image(ids: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: a gradient background, each walker a flat colour."""
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    background = np.stack([cols * 255 // WIDTH, rows * 255 // HEIGHT, np.full_like(rows, 90)], axis=-1)
    palette = np.array([[0, 0, 0], [220, 70, 60], [60, 110, 220]])
    return np.where((ids > 0)[..., None], palette[ids], background).astype(np.uint8)


def scene_inputs(frame: int) -> tuple[FrameInputs, np.ndarray]:
    """The walkers' detections with their visible masks; a walker mostly hidden is not detected."""
    inputs = frame_inputs(WALKERS, frame, embeddings=False)
    _, ids = render(WALKERS, frame)
    boxes = np.array([w.box(frame) for w in WALKERS])
    visible = np.array([(ids == i + 1).sum() for i in range(len(WALKERS))])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    keep = visible >= MIN_VISIBLE * areas
    assert inputs.masks is not None
    masks = [m for m, k in zip(inputs.masks, keep, strict=True) if k]
    kept = FrameInputs(
        inputs.detections[keep], inputs.depth, "m", masks, None, inputs.camera, inputs.segment_boxes
    )
    return kept, scene_image(ids)


def scene_gt() -> GroundTruth:
    frames = np.repeat(np.arange(1, SCENE_FRAMES + 1), len(WALKERS))
    boxes = np.array([w.box(f) for f in range(1, SCENE_FRAMES + 1) for w in WALKERS])
    return GroundTruth(
        frames=frames,
        ids=np.tile(np.arange(1, len(WALKERS) + 1), SCENE_FRAMES),
        boxes=np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1),
        consider=np.ones(frames.size),
        classes=np.ones(frames.size),
        visibility=np.ones(frames.size),
        source=Path("turnback/gt/gt.txt"),
        columns=9,
    )


def track_scene(name: str) -> SceneRun:
    config = SCENE_CONFIG.replace(association=name)
    tracker = GraspTracker(config, trace=True)
    frames, rows = [], []
    for index in range(1, SCENE_FRAMES + 1):
        inputs, image = scene_inputs(index)
        result = tracker.update(inputs)
        assert result.trace is not None
        frames.append(SceneFrame(index, inputs, image, result.trace))
        rows += [(index, int(r[4]), r[:4]) for r in result.tracks]
    boxes = np.array([box for _, _, box in rows]).reshape(-1, 4)
    results = TrackResults(
        frames=np.array([f for f, _, _ in rows]),
        ids=np.array([i for _, i, _ in rows]),
        boxes=np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1),
        scores=np.ones(len(rows)),
    )
    switches = id_switch_events(scene_gt(), results, "MOT17", INFO)
    return SceneRun(name, config, frames, results, switches)


def record_scene(
    run: SceneRun, path: Path, mode: Literal["full", "light"] = "full", name: str = "", evaluated: bool = True
) -> Path:
    """The run as `grasp-viewer run` records it, with its ID switches and metrics unless not `evaluated`
    (as for a sequence without ground truth); `name` renames the sequence."""
    from grasp_viewer.recording.writer import RecordingWriter

    info = INFO if not name else dataclasses.replace(INFO, name=name)
    with RecordingWriter(
        path, sequence=info, config=run.config.to_dict(), camera=CAMERA, mode=mode, source="test:turnback"
    ) as writer:
        for frame in run.frames:
            full = mode == "full"
            writer.log_frame(
                frame.index,
                frame.trace,
                image=frame.image if full else None,
                depth=frame.inputs.depth if full else None,
                masks=frame.inputs.masks if full else None,
            )
        if evaluated:
            writer.log_id_switches(run.switches)
            writer.log_property("metrics", {"IDSW": len(run.switches)})
    return path


@functools.cache
def traced_scene() -> dict[str, SceneRun]:
    """Both runs of the scene (traced once per test session, shared by the diff and report tests)."""
    return {name: track_scene(name) for name in RUNS}


@functools.cache
def scene_comparison() -> DiffReport:
    digests = [traced_scene()[name].digest() for name in RUNS]
    objects = gt_detections(scene_gt(), digests[0].frames, "MOT17", INFO.name)
    return explain_switches(compare_runs(digests, sequence=INFO.name, objects=objects), digests, objects)
