"""Each rule of GRASPTrack and its references pinned by a hand-built case whose expected values are
derived by hand, so that breaking the rule breaks a test: appearance and direction in the stage-1 total,
the score-dependent embedding EMA, BYTE matches leaving embeddings alone, the signs of DOCM's depth
differences, depth interpolation in ORU, which object of an occluding pair gets DANC's noise (and from
when), OCR on last observations, and the roles of the filtered depth."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from tracker.config import OCSORT, TrackerConfig
from tracker.cues import iou2d
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.kalman import BoxKalmanFilter, DepthNoise, box_to_z
from tracker.masks import InstanceMask
from tracker.track import Track

HEIGHT, WIDTH = 40, 60
BACKGROUND_M = 20.0


def frame(
    boxes: list[list[float]],
    scores: list[float] | None = None,
    embeddings: list[list[float]] | None = None,
    masks: list[InstanceMask] | None = None,
    depth: np.ndarray | None = None,
) -> FrameInputs:
    dets = np.array([[*b, s] for b, s in zip(boxes, scores or [0.9] * len(boxes), strict=True)])
    return FrameInputs(
        dets.reshape(-1, 5),
        depth,
        "m",
        masks,
        None if embeddings is None else np.array(embeddings, float).reshape(len(boxes), -1),
    )


def row_of(result_tracks: np.ndarray, track_id: int) -> int:
    """The detection row the reported track `track_id` was updated with."""
    rows = result_tracks[result_tracks[:, 4] == track_id]
    assert rows.shape[0] == 1, f"track {track_id} not reported"
    return int(rows[0, 6])


# --- appearance ------------------------------------------------------------------------------------
# Two tracks born at A = [0, 0, 10, 20] and B = [6, 0, 16, 20] (zero velocity, so predicted in place);
# next frame X = [5, 0, 15, 20] looks like A and Y = [1, 0, 11, 20] like B. By IoU X is B's and Y is A's:
# IoU(X, A) = 5*20 / (200 + 200 - 100) = 1/3, IoU(X, B) = 9*20 / (400 - 180) = 9/11 (and mirrored for Y),
# so 2D IoU alone pairs them crosswise (1/3 + 1/3 < 9/11 + 9/11). Orthogonal embeddings add 2.2 or more
# per right pair, which outweighs that, and 1/3 passes the 0.3 gate.
CROSSING_BIRTH = frame([[0, 0, 10, 20], [6, 0, 16, 20]], embeddings=[[1, 0], [0, 1]])
CROSSING_NEXT = frame([[5, 0, 15, 20], [1, 0, 11, 20]], embeddings=[[1, 0], [0, 1]])


@pytest.mark.parametrize("appearance", [True, False])
def test_appearance_is_in_the_stage_one_total(appearance: bool) -> None:
    tracker = GraspTracker(OCSORT.replace(appearance=appearance), trace=True)
    tracker.update(CROSSING_BIRTH)
    result = tracker.update(CROSSING_NEXT)
    # Track 1 was born at A, track 2 at B; X is row 0, Y row 1.
    assert (row_of(result.tracks, 1), row_of(result.tracks, 2)) == ((0, 1) if appearance else (1, 0))
    stage = result.trace.stage("high")
    expected = stage.cues["iou2d"] + stage.cues["direction"]
    if appearance:
        np.testing.assert_allclose(stage.cues["appearance"], [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)
        expected = expected + stage.cues["appearance"] * stage.cues["appearance_weight"]
    np.testing.assert_allclose(stage.cues["total"], expected, atol=1e-12)
    np.testing.assert_allclose(stage.cues["iou2d"], [[1 / 3, 9 / 11], [9 / 11, 1 / 3]], atol=1e-6)


def test_embedding_ema_weight_depends_on_the_score() -> None:
    """Deep OC-SORT: alpha = 0.95 + 0.05 * (1 - trust), trust = (score - 0.6) / 0.4, then re-normalise."""
    expected = {
        # score 0.8: trust 0.5, alpha 0.975: (0.975, 0.025) / sqrt(0.975^2 + 0.025^2 = 0.95125)
        0.8: np.array([0.975, 0.025]) / math.sqrt(0.95125),
        # score 1.0: trust 1, alpha 0.95: (0.95, 0.05) / sqrt(0.905)
        1.0: np.array([0.95, 0.05]) / math.sqrt(0.905),
        # score 0.6 + 1e-9: trust ~0, alpha ~1: the track keeps its own embedding
        0.6 + 1e-9: np.array([1.0, 0.0]),
    }
    for score, embedding in expected.items():
        tracker = GraspTracker(OCSORT.replace(appearance=True))
        tracker.update(frame([[0, 0, 10, 20]], embeddings=[[1, 0]]))
        tracker.update(frame([[0, 0, 10, 20]], scores=[score], embeddings=[[0, 1]]))
        np.testing.assert_allclose(tracker.tracks[0].embedding, embedding, atol=1e-8, err_msg=str(score))


def test_byte_matches_do_not_update_embeddings() -> None:
    tracker = GraspTracker(OCSORT.replace(appearance=True, use_byte=True), trace=True)
    tracker.update(frame([[0, 0, 10, 20]], embeddings=[[1, 0]]))
    result = tracker.update(frame([[0, 0, 10, 20]], scores=[0.3], embeddings=[[0, 1]]))
    low = result.trace.stage("low")
    assert low is not None and low.matches.tolist() == [[0, 1]]  # matched in the BYTE stage
    assert tracker.tracks[0].time_since_update == 0
    np.testing.assert_array_equal(tracker.tracks[0].embedding, [1.0, 0.0])


def test_ocr_matches_update_embeddings() -> None:
    tracker = ocr_scene(OCSORT.replace(appearance=True), embeddings=True)
    # The recovering detection's embedding (0, 1) at score 0.9 (alpha 0.9625) entered the EMA.
    np.testing.assert_allclose(
        tracker.tracks[0].embedding, np.array([0.9625, 0.0375]) / math.hypot(0.9625, 0.0375), atol=1e-8
    )


# --- direction consistency ------------------------------------------------------------------------
def test_direction_term_is_in_the_stage_one_total() -> None:
    """A track moving right: one detection ahead of its prediction, one beside it with a higher IoU.
    The direction term picks the one ahead; without it (inertia 0) IoU picks the other."""
    outcome = {}
    for inertia in (1.0, 0.0):
        tracker = GraspTracker(OCSORT.replace(inertia=inertia), trace=True)
        for k in range(5):
            tracker.update(frame([[5.0 * k, 10, 5.0 * k + 20, 30]]))
        predicted = copy.deepcopy(tracker.tracks[0]).predict()
        ahead, beside = predicted + np.array([4, 0, 4, 0]), predicted + np.array([0, 3.5, 0, 3.5])
        ious = iou2d(np.array([ahead, beside]), predicted[None, :])[:, 0]
        assert ious[1] > ious[0]  # beside wins on IoU alone
        result = tracker.update(frame([list(ahead), list(beside)]))
        stage = result.trace.stage("high")
        np.testing.assert_allclose(stage.cues["total"], stage.cues["iou2d"] + stage.cues["direction"])
        if inertia:
            assert stage.cues["direction"][0, 0] - stage.cues["direction"][1, 0] > ious[1] - ious[0]
        outcome[inertia] = row_of(result.tracks, 1)
    assert outcome == {1.0: 0, 0.0: 1}


def receding_scene(depths: list[float], depth_state: bool) -> np.ndarray:
    """A box that stays in place while its depth follows `depths`; then two detections with the same box,
    one whose mask sees depth farther than the last, one nearer. Returns the final frame's tracks."""
    tracker = GraspTracker(OCSORT.replace(docm=True, depth_state=depth_state))
    box = [10, 5, 30, 35]
    full = InstanceMask.from_box(np.array(box, float), (HEIGHT, WIDTH))
    for d in depths:
        depth = np.full((HEIGHT, WIDTH), BACKGROUND_M, np.float32)
        depth[5:35, 10:30] = d
        tracker.update(frame([box], masks=[full], depth=depth))
    depth = np.full((HEIGHT, WIDTH), BACKGROUND_M, np.float32)
    step = depths[-1] - depths[-2]
    depth[5:35, 10:20] = depths[-1] + 3 * abs(step)  # left half: farther
    depth[5:35, 20:30] = depths[-1] - 3 * abs(step)  # right half: nearer
    left = InstanceMask(10, 5, np.ones((30, 10), bool))
    right = InstanceMask(20, 5, np.ones((30, 10), bool))
    return tracker.update(frame([box, box], masks=[left, right], depth=depth)).tracks


@pytest.mark.parametrize("depth_state", [False, True])
def test_docm_depth_differences_have_the_right_signs(depth_state: bool) -> None:
    # Both detections have the same box, so only DOCM's depth components can tell them apart: a receding
    # track takes the farther detection (row 0), an approaching one the nearer (row 1). Flipping the sign
    # of either depth difference (the track's own direction, or prev -> detection) flips the choice.
    assert row_of(receding_scene([5.0, 6.0, 7.0, 8.0], depth_state), 1) == 0
    assert row_of(receding_scene([8.0, 7.0, 6.0, 5.0], depth_state), 1) == 1


# --- OCR --------------------------------------------------------------------------------------------
def ocr_scene(config: TrackerConfig, embeddings: bool = False) -> GraspTracker:
    """A walker moving 10 px/frame is seen on frames 1-3, unseen on 4-6 (its prediction runs on), and
    seen again on frame 7 where it stopped: at its last observed box. Returns the tracker after frame 7."""
    tracker = GraspTracker(config, trace=True)
    boxes = [[10.0 * k, 10, 10.0 * k + 20, 30] for k in range(3)]
    for box in boxes:
        tracker.update(frame([box], embeddings=[[1, 0]] if embeddings else None))
    empty = np.empty((0, 2)) if embeddings else None
    for _ in range(3):
        tracker.update(FrameInputs(np.empty((0, 5)), embeddings=empty))
    result = tracker.update(frame([boxes[-1]], embeddings=[[0, 1]] if embeddings else None))
    tracker.last_result = result  # type: ignore[attr-defined]
    return tracker


def test_ocr_compares_with_the_last_observation() -> None:
    tracker = ocr_scene(OCSORT)
    trace = tracker.last_result.trace  # type: ignore[attr-defined]
    high, ocr = trace.stage("high"), trace.stage("ocr")
    # The prediction ran 40 px past the detection: no stage-1 overlap; the last observation overlaps fully.
    assert high.cues["iou2d"][0, 0] == 0.0
    assert ocr is not None and ocr.cues["iou2d"][0, 0] == pytest.approx(1.0)
    assert ocr.matches.tolist() == [[0, 1]]
    assert [e.kind for e in trace.events if e.track_id == 1] == ["reupdated", "recovered"]
    assert len(tracker.tracks) == 1


# --- ORU with depth -----------------------------------------------------------------------------------
def test_oru_interpolates_depth_across_the_gap() -> None:
    """Observed at depth 5, missed for 2 frames, observed at depth 8: the virtual observations of the gap
    carry depths 6 and 7, and the real one 8 (linear in frames, like x, y, w and h)."""
    kf = BoxKalmanFilter(np.append(box_to_z(np.array([0.0, 0.0, 10.0, 20.0])), 5.0), DepthNoise())
    kf.predict()
    kf.update(np.append(box_to_z(np.array([0.0, 0.0, 10.0, 20.0])), 5.0))
    for _ in range(2):
        kf.predict()
        kf.update(None)
    kf.predict()
    kf.update(np.append(box_to_z(np.array([6.0, 0.0, 16.0, 20.0])), 8.0))
    virtual = kf.history_obs[-3:]
    assert [round(float(v[4]), 9) for v in virtual] == [6.0, 7.0, 8.0]
    assert [round(float(v[0]), 9) for v in virtual] == [7.0, 9.0, 11.0]  # x centre 5 -> 11 in 3 steps
    assert kf.last_gap == 3


# --- DANC ---------------------------------------------------------------------------------------------
# Near A = [0, 0, 10, 20] at 3 m covers far B = [1, 0, 11, 20] at 8 m but for B's last column.
# IoU(A, B) = 9*20 / (200 + 200 - 180) = 9/11 > 0.6 and B is farther, so B is occluded: O_B = 9/11 and
# lambda_B = 1 + 3 * 9/11 = 38/11; A is not occluded: lambda_A = 1.
DANC_BOXES = [[0, 0, 10, 20], [1, 0, 11, 20]]


def danc_frame(boxes: list[list[float]] = DANC_BOXES) -> FrameInputs:
    depth = np.full((HEIGHT, WIDTH), BACKGROUND_M, np.float32)
    depth[0:20, 0:10] = 3.0
    depth[0:20, 10:11] = 8.0
    near = InstanceMask.from_box(np.array(boxes[0], float), (HEIGHT, WIDTH))
    masks = [near]
    if len(boxes) > 1:
        masks.append(InstanceMask(10, 0, np.ones((20, 1), bool)))
    return frame(boxes, masks=masks, depth=depth)


def test_danc_noise_goes_to_the_farther_of_an_occluding_pair() -> None:
    tracker = GraspTracker(OCSORT.replace(danc=True))
    tracker.update(danc_frame())
    tracker.update(danc_frame())
    near, far = tracker.tracks
    assert near.kf.noise_scale == 1.0
    assert far.kf.noise_scale == pytest.approx(38 / 11, abs=1e-12)
    assert far.occlusion == pytest.approx(9 / 11, abs=1e-12)


def test_a_track_born_occluded_starts_with_its_danc_scale() -> None:
    tracker = GraspTracker(OCSORT.replace(danc=True))
    tracker.update(danc_frame())
    near, far = tracker.tracks
    assert (near.kf.noise_scale, far.kf.noise_scale) == (1.0, pytest.approx(38 / 11, abs=1e-12))
    # Without DANC nobody's noise is scaled.
    plain = GraspTracker(OCSORT.replace(docm=True))
    plain.update(danc_frame())
    assert [t.kf.noise_scale for t in plain.tracks] == [1.0, 1.0]


@pytest.mark.parametrize("depth_state", [True, False])
def test_a_missed_track_behind_a_nearer_detection_is_occluded_by_its_filtered_depth(
    depth_state: bool,
) -> None:
    """Frames 1-2 as above; on frame 3 only A is detected, at [0.2, 0, 10.2, 20]: it stays A's (IoU 9.8/10.2
    with A's prediction against 9.2/10.8 with B's), and B's track, missed, lies behind it. With the depth
    state its predicted depth (8 m) is behind A's 3 m and the overlap 9.2/10.8 = 23/27 > 0.6 gives
    lambda = 1 + 3 * 23/27 = 32/9 for the gap; without, B keeps the 38/11 of its last match."""
    tracker = GraspTracker(OCSORT.replace(danc=True, depth_state=depth_state))
    tracker.update(danc_frame())
    tracker.update(danc_frame())
    tracker.update(danc_frame([[0.2, 0, 10.2, 20]]))
    near, far = tracker.tracks
    assert near.time_since_update == 0 and far.time_since_update == 1
    expected = 32 / 9 if depth_state else 38 / 11
    assert far.kf.noise_scale == pytest.approx(expected, abs=1e-6)
    assert far.kf.frozen  # the ORU snapshot taken at this first miss keeps that scale for the gap


def test_an_unoccluded_missed_track_keeps_its_scale() -> None:
    tracker = GraspTracker(OCSORT.replace(danc=True, depth_state=True))
    tracker.update(danc_frame())
    tracker.update(danc_frame())
    tracker.update(danc_frame([[40, 0, 50, 20]]))  # A left: B's box is uncovered but B is not detected
    far = tracker.tracks[1]
    assert far.time_since_update == 1 and far.kf.noise_scale == pytest.approx(38 / 11, abs=1e-12)


# --- the filtered depth in DOCM ----------------------------------------------------------------------
def test_with_a_depth_state_docm_directions_use_the_filtered_depth() -> None:
    noise = DepthNoise()
    box = np.array([0.0, 0.0, 10.0, 20.0, 0.9])
    with_state = Track(1, box, 0, 3, depth=5.0, depth_noise=noise, docm_depth_scale=1.0)
    raw = Track(1, box, 0, 3, depth=5.0, docm_depth_scale=1.0)
    for track in (with_state, raw):
        for d in (5.2, 7.9, 5.9):  # a noisy, slowly receding depth
            track.predict()
            track.update(box, 0, depth=d)
    assert raw.last_depth == 5.9
    assert with_state.last_depth == float(with_state.kf.x[4]) and with_state.last_depth != 5.9
    # The direction's depth component is the filtered change between the observations it spans.
    start = with_state.observations[min(with_state.observations)][1]
    dd = with_state.last_depth - start
    assert with_state.velocity[2] == pytest.approx(dd / (abs(dd) + 1e-6))
    assert raw.velocity[2] == pytest.approx((5.9 - 5.2) / (abs(5.9 - 5.2) + 1e-6))


# --- the depth state on a scene ---------------------------------------------------------------------
@pytest.mark.slow
def test_the_depth_state_changes_outputs_on_the_approach_scenario() -> None:
    """Walkers approaching and receding on one line of sight, with depth that drifts in scale from frame
    to frame by 10 % (as monocular depth does; exact depth is smooth, and the filtered depth then equals
    the measured one to within rounding). With the depth state DOCM reads the smoothed depth trajectory;
    without, the raw mask means: the decisions differ."""
    from tracker.config import GRASPTRACK
    from tracker.io.synthetic import load_scenario
    from tracker.perception.pipeline import Perception
    from tracker.perception.synthetic import SyntheticPerception

    sequence = load_scenario("approach", seed=0)
    providers = SyntheticPerception.for_sequence(sequence)
    perception = Perception(
        providers.detector, providers.depth, providers.segmenter, providers.embedder, providers.camera
    )
    rng = np.random.default_rng(0)
    frames = []
    for perceived in perception.frames(sequence):
        inputs = perceived.inputs()
        jitter = np.float32(1.0 + 0.1 * rng.normal())
        frames.append(
            FrameInputs(
                inputs.detections,
                inputs.depth * jitter,
                "m",
                inputs.masks,
                inputs.embeddings,
                inputs.camera,
                inputs.segment_boxes,
            )
        )
    outputs = {}
    for depth_state in (True, False):
        # A fixed voxel edge: the default follows the depth's scale, which would hide the jitter's effect.
        # OCR on last observed clouds: the decisions that differ are recoveries; with the default
        # (last_box_mask, both clouds on this frame's depth) the outputs on this scene were equal for
        # seeds 0-3 at 10 % and 20 % jitter, so the unit tests above guard the state itself.
        config = GRASPTRACK.replace(depth_state=depth_state, voxel_size=0.2, ocr_track_cloud="last_observed")
        tracker = GraspTracker(config)
        outputs[depth_state] = [tracker.update(inputs).tracks for inputs in frames]
    differing = sum(not np.array_equal(a, b) for a, b in zip(outputs[True], outputs[False], strict=True))
    assert differing > 0
