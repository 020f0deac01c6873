"""The tracker as a whole: OC-SORT reference equality, GRASPTrack on array inputs, the FrameTrace."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.helpers.scenes import Walker, frame_inputs
from tests.helpers.shared_data import MOT15, REFERENCE
from tracker import grasptrack
from tracker.ablation import study
from tracker.config import GRASPTRACK, OCSORT, TrackerConfig
from tracker.frame import FrameInputs
from tracker.grasptrack import GraspTracker
from tracker.io.mot import read_detections, read_seqinfo


def run_ocsort_rows(sequence: Path, det_file: str, config: TrackerConfig) -> list[list[float]]:
    info = read_seqinfo(sequence / "seqinfo.ini")
    dets = read_detections(sequence / "det" / det_file)
    tracker = GraspTracker(config)
    rows = []
    for frame in range(1, info.length + 1):
        for row in tracker.update(FrameInputs(dets.frame(frame))).tracks:
            x1, y1, x2, y2 = row[:4]
            rows.append([frame, row[4], x1, y1, x2 - x1, y2 - y1])
    return rows


def read_reference(path: Path) -> list[list[float]]:
    return [[float(v) for v in line.split(",")[:6]] for line in path.read_text().splitlines()]


@pytest.mark.shared("reference", "ocsort")
@pytest.mark.parametrize(("use_byte", "folder"), [(False, "frcnn"), (True, "frcnn_byte")])
def test_ocsort_preset_equals_reference_row_for_row(use_byte: bool, folder: str) -> None:
    ours = run_ocsort_rows(MOT15 / "TUD-Campus", "det_sort_frcnn.txt", OCSORT.replace(use_byte=use_byte))
    reference = read_reference(REFERENCE / "ocsort" / folder / "TUD-Campus.txt")
    assert len(ours) == len(reference)
    for mine, ref in zip(ours, reference, strict=True):
        assert mine[:2] == ref[:2]
        np.testing.assert_allclose(mine[2:], ref[2:], atol=1e-3)


WALKERS = [
    Walker(10, 60, 40, 100, 4.0, 3.0),  # near, walking right: crosses the far one
    Walker(260, 70, 38, 95, 9.0, -3.0),  # far, walking left
    Walker(130, 30, 30, 80, 7.0, 0.0, 0.5, 0.02),  # slowly walking down and away
]


def run_traced(config: TrackerConfig, frames: int = 60, drop: dict[int, set[int]] | None = None):
    tracker = GraspTracker(config, trace=True)
    results = []
    for frame in range(frames):
        inputs = frame_inputs(WALKERS, frame)
        hidden = (drop or {}).get(frame, set())
        if hidden:
            keep = [i for i in range(len(WALKERS)) if i not in hidden]
            inputs = FrameInputs(
                inputs.detections[keep],
                inputs.depth,
                "m",
                [inputs.masks[i] for i in keep],
                inputs.embeddings[keep],
                inputs.camera,
                inputs.segment_boxes,
            )
        results.append(tracker.update(inputs))
    return results


def test_grasptrack_fills_every_trace_field() -> None:
    # Walker 2 vanishes for frames 20-22 (lost, then ORU re-update) and walker 0 for good from frame 30.
    drop = {f: {2} for f in (20, 21, 22)} | {f: {0} for f in range(30, 70)}
    results = run_traced(GRASPTRACK, frames=70, drop=drop)
    traces = [r.trace for r in results]
    assert all(t is not None for t in traces)
    kinds = {e.kind for t in traces for e in t.events}
    assert {"birth", "lost", "reupdated", "death"} <= kinds
    t = traces[15]
    dets = t.detections
    assert dets.boxes.shape == (3, 5) and dets.tier.tolist() == [2, 2, 2]
    assert np.isfinite(dets.depth).all() and dets.occlusion.shape == (3,) and dets.occluder.shape == (3,)
    assert len(dets.clouds) == 3 and all(c.shape[0] > 100 for c in dets.clouds)
    assert len(t.tracks) == 3
    for track in t.tracks:
        assert track.state.shape == (9,) and track.covariance.shape == (9, 9)
        assert track.cloud.shape[0] > 0
        assert track.posterior_state is not None and track.posterior_covariance is not None
        assert track.noise_scale >= 1.0 and track.age > 0
    stage = t.stage("high")
    assert stage is not None and stage.geometric_cue == "voxel_iou"
    assert set(stage.cues) == {
        "iou2d",
        "mask_iou",
        "voxel_iou",
        "direction",
        "appearance",
        "appearance_weight",
        "total",
    }
    assert all(m.shape == (3, 3) for m in stage.cues.values())
    assert stage.gate.dtype == bool and stage.matches.shape == (3, 2)
    assert sorted(stage.matches[:, 1].tolist()) == [1, 2, 3]
    np.testing.assert_array_equal(t.outputs[:, 4], results[15].tracks[:, 4])


def test_danc_scale_rises_when_the_far_walker_is_occluded() -> None:
    results = run_traced(GRASPTRACK, frames=60)
    occluded = [
        (r.trace.frame_index, d) for r in results for d in np.flatnonzero(r.trace.detections.occlusion)
    ]
    assert occluded, "the crossing walkers overlap above 0.6 IoU somewhere"
    frame, det = occluded[0]
    trace = results[frame - 1].trace
    assert trace.detections.depth[det] > trace.detections.depth[trace.detections.occluder[det]]
    # The next prediction of the track matched to that detection uses the scaled process noise, 1 + 3 *
    # the IoU of the two boxes, the IoU worked out here from their corners.
    (ax1, ay1, ax2, ay2), (bx1, by1, bx2, by2) = (
        trace.detections.boxes[i, :4] for i in (det, trace.detections.occluder[det])
    )
    inter = max(0.0, min(ax2, bx2) - max(ax1, bx1)) * max(0.0, min(ay2, by2) - max(ay1, by1))
    iou = inter / ((ax2 - ax1) * (ay2 - ay1) + (bx2 - bx1) * (by2 - by1) - inter)
    track_id = int(next(m[1] for s in trace.stages for m in s.matches if m[0] == det))
    following = results[frame].trace.track(track_id)
    assert iou > 0.6 and following.noise_scale == pytest.approx(1.0 + 3.0 * iou)


def test_ocr_recovers_a_stopped_walker_from_its_last_observation() -> None:
    """A fast walker stops while unseen: its prediction runs away, OCR matches its last observation."""
    walkers = [Walker(20, 60, 40, 100, 5.0, 8.0)]
    tracker = GraspTracker(GRASPTRACK, trace=True)
    stop_at = 15
    events = []
    for frame in range(30):
        if stop_at <= frame < stop_at + 6:
            inputs = frame_inputs(walkers, stop_at - 1)
            inputs = FrameInputs(
                np.empty((0, 5)),
                inputs.depth,
                "m",
                [],
                np.empty((0, 16)),
                inputs.camera,
                inputs.segment_boxes,
            )
        else:
            inputs = frame_inputs(walkers, min(frame, stop_at - 1))
        events += tracker.update(inputs).trace.events
    recovered = [e for e in events if e.kind == "recovered"]
    assert recovered and recovered[0].track_id == 1


def test_tracing_off_builds_no_trace(monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*args, **kwargs):
        raise AssertionError("tracing work with trace=False")

    for builder in ("track_trace", "finish_track_traces", "detection_trace", "stage_trace"):
        monkeypatch.setattr(grasptrack, builder, forbidden)
    tracker = GraspTracker(GRASPTRACK, trace=False)
    for frame in range(10):
        assert tracker.update(frame_inputs(WALKERS, frame)).trace is None


def test_identical_inputs_give_identical_results() -> None:
    first = [r.tracks for r in run_traced(GRASPTRACK)]
    second = [r.tracks for r in run_traced(GRASPTRACK)]
    assert all(a.tobytes() == b.tobytes() for a, b in zip(first, second, strict=True))


def identity_map(outputs_a: list[np.ndarray], outputs_b: list[np.ndarray], order: list[np.ndarray]) -> None:
    """Outputs of a run on permuted detections equal the original up to a consistent id relabelling."""
    mapping: dict[int, int] = {}
    for a, b, perm in zip(outputs_a, outputs_b, order, strict=True):
        assert a.shape == b.shape
        by_det_a = {int(r[6]): r for r in a}
        for row in b:
            original = by_det_a[int(perm[int(row[6])])]
            np.testing.assert_allclose(row[:4], original[:4], atol=1e-9)
            assert mapping.setdefault(int(row[4]), int(original[4])) == int(original[4])
    assert len(set(mapping.values())) == len(mapping)


@pytest.mark.shared("mot15", "TUD-Stadtmitte")
@pytest.mark.parametrize("use_byte", [False, True])
def test_ocsort_is_independent_of_detection_order(use_byte: bool) -> None:
    sequence = MOT15 / "TUD-Stadtmitte"
    dets = read_detections(sequence / "det" / "det_sort_frcnn.txt")
    rng = np.random.default_rng(11)
    config = OCSORT.replace(use_byte=use_byte)
    plain, permuted, orders = GraspTracker(config), GraspTracker(config), []
    outputs_a, outputs_b = [], []
    for frame in range(1, 180):
        boxes = dets.frame(frame)
        order = rng.permutation(boxes.shape[0])
        orders.append(order)
        outputs_a.append(plain.update(FrameInputs(boxes)).tracks)
        outputs_b.append(permuted.update(FrameInputs(boxes[order])).tracks)
    identity_map(outputs_a, outputs_b, orders)


def test_grasptrack_is_independent_of_detection_order() -> None:
    rng = np.random.default_rng(3)
    plain, permuted = GraspTracker(GRASPTRACK), GraspTracker(GRASPTRACK)
    outputs_a, outputs_b, orders = [], [], []
    for frame in range(60):
        inputs = frame_inputs(WALKERS, frame)
        order = rng.permutation(len(WALKERS))
        shuffled = FrameInputs(
            inputs.detections[order],
            inputs.depth,
            "m",
            [inputs.masks[i] for i in order],
            inputs.embeddings[order],
            inputs.camera,
            inputs.segment_boxes,
        )
        outputs_a.append(plain.update(inputs).tracks)
        outputs_b.append(permuted.update(shuffled).tracks)
        orders.append(order)
    identity_map(outputs_a, outputs_b, orders)


def test_association_switch_changes_only_the_geometric_cue() -> None:
    voxel = run_traced(GRASPTRACK)
    planar = run_traced(GRASPTRACK.replace(association="iou2d"))
    stage_v, stage_p = voxel[10].trace.stage("high"), planar[10].trace.stage("high")
    assert stage_v.geometric_cue == "voxel_iou" and stage_p.geometric_cue == "iou2d"
    # Both traces carry both cues; the direction and appearance cues agree where tracks agree.
    np.testing.assert_allclose(stage_v.cues["iou2d"], stage_p.cues["iou2d"])
    np.testing.assert_allclose(stage_v.cues["direction"], stage_p.cues["direction"])


def test_grasptrack_without_depth_says_so() -> None:
    with pytest.raises(ValueError, match="depth"):
        GraspTracker(GRASPTRACK).update(FrameInputs(np.array([[0.0, 0.0, 10.0, 20.0, 0.9]])))


def test_config_rejects_impossible_values() -> None:
    with pytest.raises(ValueError, match="det_thresh"):
        TrackerConfig(det_thresh=1.5)
    with pytest.raises(ValueError, match="association"):
        TrackerConfig(association="chamfer")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="voxel_size"):
        GRASPTRACK.replace(voxel_size=0.0)
    with pytest.raises(ValueError, match="unknown tracker config fields: colour"):
        TrackerConfig.from_dict({"colour": 1})
    assert TrackerConfig.from_dict(GRASPTRACK.to_dict()) == GRASPTRACK


def test_frame_inputs_validation() -> None:
    with pytest.raises(ValueError, match=r"shape \(N, 5\)"):
        FrameInputs(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="row 1 is not finite"):
        FrameInputs(np.array([[0, 0, 1, 1, 0.9], [0, 0, np.nan, 1, 0.9]]))
    with pytest.raises(ValueError, match="row 0 has non-positive width"):
        FrameInputs(np.array([[5, 0, 1, 1, 0.9]]))
    with pytest.raises(ValueError, match="got 1 masks for 2 detections"):
        FrameInputs(
            np.array([[0, 0, 1, 1, 0.9], [0, 0, 2, 2, 0.8]]), masks=[frame_inputs(WALKERS, 0).masks[0]]
        )
    with pytest.raises(ValueError, match=r"embeddings must have shape \(1, D\)"):
        FrameInputs(np.array([[0, 0, 1, 1, 0.9]]), embeddings=np.zeros((2, 4)))
    assert FrameInputs(np.empty((0, 5))).detections.shape == (0, 5)


@pytest.mark.parametrize("trace", [False, True])
def test_a_frame_without_detections_keeps_voxel_tracking_going(trace: bool) -> None:
    """Tracks alive, nothing detected: no clouds are needed, the tracks just miss a frame."""
    tracker = GraspTracker(GRASPTRACK, trace=trace)
    first = frame_inputs(WALKERS, 0)
    tracker.update(first)
    empty = FrameInputs(
        np.empty((0, 5)), first.depth, "m", [], np.empty((0, 16)), first.camera, first.segment_boxes
    )
    for _ in range(3):
        assert tracker.update(empty).tracks.shape == (0, 7)
    assert len(tracker.tracks) == 3 and all(t.time_since_update == 3 for t in tracker.tracks)
    tracker.update(frame_inputs(WALKERS, 4))
    # Matched again (not reported yet: the hit streak restarts, OC-SORT's min_hits rule).
    assert len(tracker.tracks) == 3 and all(t.time_since_update == 0 for t in tracker.tracks)


def _without(inputs: FrameInputs, missing: frozenset[str]) -> FrameInputs:
    return FrameInputs(
        inputs.detections,
        None if "depth" in missing else inputs.depth,
        "m",
        None if "masks" in missing else inputs.masks,
        None if "embeddings" in missing else inputs.embeddings,
        None if "camera" in missing else inputs.camera,
        None if "segmenter" in missing else inputs.segment_boxes,
    )


def _outcome(config: TrackerConfig, trace: bool, missing: frozenset[str]) -> list[np.ndarray] | str:
    """Every frame's reported tracks, or the error the tracker refused the inputs with."""
    tracker = GraspTracker(config, trace=trace)
    try:
        return [tracker.update(_without(frame_inputs(WALKERS, f), missing)).tracks for f in range(8)]
    except ValueError as error:
        return f"ValueError: {error}"


PRESET_ROWS = {
    "ocsort": OCSORT,
    "ocsort+byte": OCSORT.replace(use_byte=True),
    "grasptrack": GRASPTRACK,
    "grasptrack iou2d": GRASPTRACK.replace(association="iou2d"),
    "grasptrack box": GRASPTRACK.replace(projection="box"),
    "grasptrack last-observed": GRASPTRACK.replace(track_cloud="last_observed"),
    "grasptrack voxel occlusion": GRASPTRACK.replace(occlusion_test="voxel", association="iou2d"),
    **{f"ablation {row.name}": row.config for row in study("components").rows},
    **{f"cue {row.name}": row.config for row in study("cues").rows},
    **{f"ocr {row.name}": row.config for row in study("ocr-cloud").rows},
    "mask_iou last-observed": GRASPTRACK.replace(association="mask_iou", track_cloud="last_observed"),
}
MISSING = [
    frozenset(s)
    for s in ((), ("masks",), ("camera",), ("segmenter",), ("embeddings",), ("depth",), ("masks", "camera"))
]


@pytest.mark.parametrize("missing", MISSING, ids=lambda m: "+".join(sorted(m)) or "all-inputs")
@pytest.mark.parametrize("name", list(PRESET_ROWS))
def test_tracing_never_changes_behaviour(name: str, missing: frozenset[str]) -> None:
    """trace=True and trace=False accept and refuse the same inputs and report the same tracks, for every
    preset and ablation row and every combination of missing inputs (the ocsort preset with a depth map
    and no masks used to raise only when tracing)."""
    config = PRESET_ROWS[name]
    plain, traced = _outcome(config, False, missing), _outcome(config, True, missing)
    if isinstance(plain, str) or isinstance(traced, str):
        assert plain == traced
    else:
        assert all(np.array_equal(a, b) for a, b in zip(plain, traced, strict=True))
