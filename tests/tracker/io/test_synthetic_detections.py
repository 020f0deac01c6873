"""Detection noise model: determinism, misses that rise with occlusion, scores, jitter, false positives."""

from __future__ import annotations

import numpy as np

from tracker.io.synthetic import load_scenario
from tracker.io.synthetic.detections import (
    DetectionNoise,
    expected_score,
    miss_probability,
    synthetic_detections,
)
from tracker.io.synthetic.render import FrameAnnotations
from tracker.io.synthetic.scenarios import STREET_RIG

FRAMES = 400


def people_at(visibility: np.ndarray) -> FrameAnnotations:
    """One row of people 150 px tall across the image, with the given visibilities."""
    count = visibility.size
    x = np.linspace(40, 860, count)
    boxes = np.stack([x, np.full(count, 200.0), x + 60.0, np.full(count, 350.0)], axis=1)
    covered = np.full(count, 4000)
    visible = np.rint(visibility * covered).astype(np.int64)
    return FrameAnnotations(np.arange(1, count + 1), boxes, visible / covered, visible, covered)


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    h = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    area = lambda x: (x[:, 2] - x[:, 0]) * (x[:, 3] - x[:, 1])  # noqa: E731
    inter = w * h
    return inter / (area(a)[:, None] + area(b)[None, :] - inter)


def detections_over_frames(annotations: FrameAnnotations, noise: DetectionNoise) -> list[np.ndarray]:
    return [
        synthetic_detections(annotations, STREET_RIG, noise, seed=0, frame=f) for f in range(1, FRAMES + 1)
    ]


def test_same_seed_same_detections_other_seed_others() -> None:
    a = load_scenario("crossing", frames=5)
    b = load_scenario("crossing", frames=5)
    c = load_scenario("crossing", seed=7, frames=5)
    for frame in range(1, 6):
        assert a.detections(frame).tobytes() == b.detections(frame).tobytes()
    assert any(a.detections(f).tobytes() != c.detections(f).tobytes() for f in range(1, 6))


def test_miss_rate_rises_with_occlusion_and_scores_fall() -> None:
    visibility = np.array([1.0, 0.8, 0.6, 0.4, 0.2, 0.05, 0.0])
    annotations = people_at(visibility)
    noise = DetectionNoise(false_positives_per_frame=0.0)
    hits = np.zeros(visibility.size)
    scores: list[list[float]] = [[] for _ in visibility]
    for detections in detections_over_frames(annotations, noise):
        if detections.shape[0] == 0:
            continue
        overlap = iou(annotations.boxes, detections[:, :4])
        for person in range(visibility.size):
            best = int(np.argmax(overlap[person]))
            if overlap[person, best] > 0.5:
                hits[person] += 1
                scores[person].append(float(detections[best, 4]))
    miss_rate = 1.0 - hits / FRAMES
    assert (np.diff(miss_rate) >= -0.03).all(), f"miss rate should rise as visibility falls: {miss_rate}"
    assert miss_rate[0] < noise.base_miss_rate + 0.04 and miss_rate[4] > 0.5 and miss_rate[-1] == 1.0
    np.testing.assert_allclose(
        miss_rate[:-1], miss_probability(visibility, np.full(7, 150.0), noise)[:-1], atol=0.06
    )
    mean_scores = [np.mean(s) for s in scores[:-1]]
    assert (np.diff(mean_scores) < 0).all() and mean_scores[0] > 0.85
    # Partly hidden people land in BYTE's low band (0.1, 0.6).
    assert 0.1 < mean_scores[3] < 0.6 and 0.1 < mean_scores[4] < 0.6
    np.testing.assert_allclose(mean_scores, expected_score(visibility[:-1], np.full(6, 150.0)), atol=0.03)


def test_edges_jitter_in_proportion_to_size_and_more_when_hidden() -> None:
    annotations = people_at(np.array([1.0, 0.3]))
    noise = DetectionNoise(false_positives_per_frame=0.0, base_miss_rate=0.0, occlusion_onset=0.01)
    errors: list[list[np.ndarray]] = [[], []]
    for detections in detections_over_frames(annotations, noise):
        overlap = iou(annotations.boxes, detections[:, :4])
        for person in range(2):
            errors[person].append(detections[int(np.argmax(overlap[person])), :4] - annotations.boxes[person])
    std_visible, std_hidden = np.std(errors[0], axis=0), np.std(errors[1], axis=0)
    # Boxes are 60 x 150 px: x edges jitter 3% of 60, y edges 3% of 150.
    np.testing.assert_allclose(std_visible, [1.8, 4.5, 1.8, 4.5], rtol=0.15)
    np.testing.assert_allclose(std_hidden / std_visible, 1 + 2.0 * 0.7, rtol=0.15)


def test_false_positives_are_person_sized_in_empty_places() -> None:
    annotations = people_at(np.ones(3))
    noise = DetectionNoise(false_positives_per_frame=1.0, base_miss_rate=0.0)
    false = []
    for detections in detections_over_frames(annotations, noise):
        overlap = iou(detections[:, :4], annotations.boxes).max(axis=1)
        false.append(detections[overlap < 0.3])
        assert (np.diff(detections[:, 4]) <= 0).all(), "highest score first"
    boxes = np.concatenate(false)
    assert 0.7 * FRAMES < boxes.shape[0] < 1.3 * FRAMES
    assert (iou(boxes[:, :4], annotations.boxes).max(axis=1) < 0.05).all()
    assert (boxes[:, 0] >= 0).all() and (boxes[:, 2] <= 960).all() and (boxes[:, 3] <= 540).all()
    aspect = (boxes[:, 2] - boxes[:, 0]) / (boxes[:, 3] - boxes[:, 1])
    assert ((aspect >= 0.3) & (aspect <= 0.5)).all()
    assert ((boxes[:, 4] >= 0.1) & (boxes[:, 4] <= 0.7)).all()


def test_scenario_detections_have_low_and_high_scores() -> None:
    sequence = load_scenario("demo")
    scores = np.concatenate([sequence.detections(f)[:, 4] for f in range(1, 121)])
    assert (scores > 0.6).mean() > 0.7
    assert ((scores > 0.1) & (scores < 0.6)).sum() >= 20
