"""Synthetic providers: protocols, the SAM-like segmenter, the ReID stand-in, depth, camera, a tracker run."""

from __future__ import annotations

import numpy as np
import pytest

from tracker.config import GRASPTRACK
from tracker.errors import InputError
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.io.sequence import FrameContext
from tracker.io.synthetic import load_scenario
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.perception.base import CameraSource, DepthEstimator, Detector, Embedder, Segmenter
from tracker.perception.synthetic import SyntheticPerception

FRAME = 25
"""A demo frame where walkers 2 and 4 are partly hidden behind walkers 1 and 3."""


@pytest.fixture(scope="module")
def demo() -> SyntheticSequence:
    return load_scenario("demo", frames=60)


@pytest.fixture(scope="module")
def perception(demo: SyntheticSequence) -> SyntheticPerception:
    return SyntheticPerception.for_sequence(demo)


def test_providers_implement_the_protocols(perception: SyntheticPerception) -> None:
    assert isinstance(perception.detector, Detector)
    assert isinstance(perception.depth, DepthEstimator)
    assert isinstance(perception.segmenter, Segmenter)
    assert isinstance(perception.embedder, Embedder)
    assert isinstance(perception.camera, CameraSource)
    for provider in (perception.detector, perception.depth, perception.segmenter, perception.embedder):
        description = provider.describe()
        assert description["kind"].startswith("synthetic-")
        assert description["scenario"] == "demo" and description["seed"] == 0
    assert "edge_jitter" in perception.detector.describe()["noise"]
    assert perception.embedder.describe()["noise"] == perception.embedder.noise


def test_depth_camera_and_detections_come_from_the_render(
    demo: SyntheticSequence, perception: SyntheticPerception
) -> None:
    context = FrameContext(demo, FRAME)
    assert perception.depth.unit == "m"
    depth = perception.depth.estimate(context, np.empty((0, 5)))
    np.testing.assert_array_equal(depth, demo.depth(FRAME))
    assert perception.camera.camera(demo.info) == demo.camera
    np.testing.assert_array_equal(perception.detector.detect(context), demo.detections(FRAME))


def test_segmenter_returns_the_prompted_person(
    demo: SyntheticSequence, perception: SyntheticPerception
) -> None:
    rendered = demo.frame(FRAME)
    annotations = rendered.annotations
    # Prompt with each person's full-extent box, slightly shifted, hidden people included.
    prompts = annotations.boxes + np.array([3.0, -2.0, 3.0, -2.0])
    masks = perception.segmenter.segment(FrameContext(demo, FRAME), prompts)
    assert annotations.visibility.min() < 0.9
    for person_id, prompt, mask in zip(annotations.ids, prompts, masks, strict=True):
        full = mask.to_full(rendered.depth.shape)
        ids_under = np.unique(rendered.instance_ids[full])
        assert ids_under.tolist() == [person_id]
        _, cols = np.nonzero(full)
        assert (cols + 0.5 >= prompt[0]).all() and (cols + 0.5 <= prompt[2]).all()
        # All of the person's visible pixels inside the prompt, and nothing else.
        inside = rendered.instance_ids == person_id
        r, c = np.nonzero(inside)
        in_prompt = (
            (c + 0.5 >= prompt[0]) & (c + 0.5 <= prompt[2]) & (r + 0.5 >= prompt[1]) & (r + 0.5 <= prompt[3])
        )
        assert mask.area == int(in_prompt.sum())
    empty = perception.segmenter.segment(FrameContext(demo, FRAME), np.array([[0.0, 0.0, 40.0, 20.0]]))
    assert empty[0].area == 0


def test_embeddings_are_unit_and_tell_people_apart(
    demo: SyntheticSequence, perception: SyntheticPerception
) -> None:
    frames = (46, 52)
    annotations = [demo.annotations(f) for f in frames]
    # People fully in view in both frames (an occluded person's crop shows the occluder too).
    clear = [set(a.ids[a.visibility > 0.97].tolist()) for a in annotations]
    people = np.array(sorted(clear[0] & clear[1]))
    assert people.size >= 3
    emb = [
        perception.embedder.embed(FrameContext(demo, f), a.boxes[np.isin(a.ids, people)])
        for f, a in zip(frames, annotations, strict=True)
    ]
    assert emb[0].dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb[0], axis=1), 1.0, rtol=1e-6)
    similarity = emb[0] @ emb[1].T
    same, different = np.diag(similarity), similarity[~np.eye(people.size, dtype=bool)]
    assert same.mean() > 0.7 and different.mean() < 0.55
    # Rank-1 re-identification: each person is most similar to themselves in the other frame.
    np.testing.assert_array_equal(np.argmax(similarity, axis=1), np.arange(people.size))
    box = annotations[0].boxes[np.isin(annotations[0].ids, people)][:1]
    np.testing.assert_array_equal(perception.embedder.embed(FrameContext(demo, frames[0]), box)[0], emb[0][0])


def test_an_occluded_crop_looks_like_its_occluder(
    demo: SyntheticSequence, perception: SyntheticPerception
) -> None:
    def box(frame: int, person_id: int) -> np.ndarray:
        annotations = demo.annotations(frame)
        return annotations.boxes[annotations.ids == person_id]

    front, hidden = perception.embedder.embed(
        FrameContext(demo, FRAME), np.vstack([box(FRAME, 1), box(FRAME, 2)])
    )
    (clear,) = perception.embedder.embed(FrameContext(demo, 52), box(52, 2))
    # Walker 2 is 40% visible behind walker 1: its crop is closer to walker 1 than to itself seen clearly.
    assert hidden @ front > hidden @ clear


def test_dancers_look_alike() -> None:
    dance = load_scenario("dance", frames=2)
    embedder = SyntheticPerception.for_sequence(dance).embedder
    annotations = dance.annotations(1)
    emb = embedder.embed(FrameContext(dance, 1), annotations.boxes)
    off_diagonal = (emb @ emb.T)[~np.eye(emb.shape[0], dtype=bool)]
    assert off_diagonal.mean() > 0.75


def test_providers_refuse_frames_of_another_sequence(perception: SyntheticPerception) -> None:
    other = load_scenario("crossing", frames=2)
    with pytest.raises(InputError, match="works only on scenario:demo"):
        perception.detector.detect(FrameContext(other, 1))
    with pytest.raises(InputError, match="is 960x540"):
        from tracker.io.mot import SequenceInfo

        perception.camera.camera(SequenceInfo("x", 10, 640, 480, 25.0))


@pytest.mark.parametrize("association", ["voxel", "iou2d"])
def test_the_tracker_runs_on_synthetic_perception(association: str) -> None:
    sequence = load_scenario("crossing", frames=8)
    perception = SyntheticPerception.for_sequence(sequence)
    tracker = GraspTracker(GRASPTRACK.replace(association=association))
    for frame in range(1, 9):
        context = FrameContext(sequence, frame)
        detections = perception.detector.detect(context)
        inputs = FrameInputs(
            detections=detections,
            depth=perception.depth.estimate(context, detections),
            depth_unit=perception.depth.unit,
            masks=perception.segmenter.segment(context, detections[:, :4]),
            embeddings=perception.embedder.embed(context, detections[:, :4]),
            camera=perception.camera.camera(sequence.info),
            segment_boxes=lambda boxes, context=context: perception.segmenter.segment(context, boxes),
        )
        result = tracker.update(inputs)
    assert result.tracks.shape[0] >= 3
