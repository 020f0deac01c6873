"""Two tracker runs on the same detections, compared: the ID switches only one run makes, where the runs'
assignments diverge, and the cue values behind each decision. Plain data in (each run's per-frame
digest of its FrameTrace, its ID switches against ground truth), a DiffReport out; no CLI, no Rerun.

Both runs saw the same detections (the same rows of the same cached perception), so a detection row is
a key common to both. What a run did with it at a frame: the track it was matched to or started, and
which stage decided (high, low, ocr, or birth).

Divergence. A correspondence between the two runs' track ids is built frame by frame, in frame order:
at frame t, a detection that run A assigns to track a and run B to track b pairs a with b, if neither is
paired yet (each id pairs once, for good). The runs *agree* about a detection at frame t when both leave
it unassigned or assign it to paired tracks (pairs made at t included); they *disagree* otherwise (one
assigns it and the other does not, or a or b is paired with another track). The divergence frame of an
ID switch (frame f, GT id g) is the first frame of the latest streak of frames, up to and including f,
in which the runs disagree about g's detection: usually the streak that ends at f; when the runs agree
at f (e.g. the other run made the same change of track a few frames earlier), the last streak before
it. Frames where g has no detection are skipped (they neither extend nor end a streak). None when the
runs never disagree about g's detection up to f.
g's detection at frame t < f: with ground truth, the detection that a maximum-IoU one-to-one matching
(IoU >= 0.5) between the frame's evaluated GT boxes and its detections gives g; without it (recordings
carry no GT boxes), the detection the switch's previous track took in the switching run. At f itself
it is the detection the new track took.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from tracker.cues import iou2d
from tracker.decisions import Decisions, decisions
from tracker.frame import CloudStats
from tracker.hungarian import linear_sum_assignment
from tracker.io.mot import GroundTruth
from tracker.metrics import FragmentEvent, IdSwitchEvent
from tracker.metrics.preprocess import PEDESTRIAN, Benchmark, infer_benchmark, parse_benchmark
from tracker.trace import FrameTrace, StageTrace, TrackTrace

if TYPE_CHECKING:
    from grasp_viewer.triage.fragment_causes import ExplainedFragment
    from grasp_viewer.triage.switch_causes import SwitchCause

GT_MATCH_IOU = 0.5
"""IoU a GT box and a detection need to be the same object (CLEAR's threshold)."""

CUE_LABELS = {
    "iou2d": "2D IoU",
    "voxel_iou": "voxel IoU",
    "direction": "direction",
    "appearance": "appearance",
    "appearance_weight": "app. weight",
    "total": "total",
}
"""Display names of the cues, in display order (the direction cue is OCM in 2D, DOCM with depth)."""

DivergenceBasis = Literal["ground truth", "tracks"]


# --- what is kept of each frame of a run ---------------------------------------------------------------
@dataclass(frozen=True)
class TrackFacts:
    """A live track as the stages saw it (after this frame's prediction)."""

    track_id: int
    depth: float
    """Predicted depth (the KF state's d; NaN without the depth state)."""
    noise_scale: float
    occlusion: float


@dataclass(frozen=True)
class FrameDigest:
    """What the diff keeps of a frame of a run: no clouds, voxels or covariances."""

    frame: int
    boxes: np.ndarray
    """(N, 5) detections x1, y1, x2, y2, score."""
    depth: np.ndarray
    occlusion: np.ndarray
    occluder: np.ndarray
    stages: tuple[StageTrace, ...]
    tracks: Mapping[int, TrackFacts]
    taken: Decisions
    """Which track took each detection, and what decided it."""
    voxel_size: float = math.nan
    """The voxel edge of the frame, in its depth unit (FrameTrace.voxel_size)."""
    tiers: np.ndarray = field(default_factory=lambda: np.empty(0, np.int8))
    """(N,) each detection's tier (DetectionTrace.tier: 2 high, 1 low, 0 dropped)."""
    reported: np.ndarray = field(default_factory=lambda: np.empty((0, 5)))
    """(M, 5) the tracks the tracker reported this frame: x1, y1, x2, y2, track id."""

    @classmethod
    def from_trace(cls, frame: int, trace: FrameTrace) -> FrameDigest:
        """frame: the sequence's frame number (the trace counts tracker steps). The trace may come from
        the tracker or from a recording (Recording.trace): the digest is the same."""
        dets = trace.detections
        tracks = {t.track_id: _track_facts(t) for t in trace.tracks}
        stages = tuple(trace.stages)
        return cls(
            frame,
            dets.boxes,
            dets.depth,
            dets.occlusion,
            dets.occluder,
            stages,
            tracks,
            decisions(trace),
            trace.voxel_size,
            dets.tier,
            trace.outputs[:, :5],
        )


def _track_facts(track: TrackTrace) -> TrackFacts:
    depth = float(track.state[4]) if track.state.shape[0] == 9 else math.nan
    return TrackFacts(track.track_id, depth, track.noise_scale, track.occlusion)


@dataclass
class RunDigest:
    """One run: its name (e.g. the association), config, per-frame digests and GT ID switches."""

    name: str
    config: Mapping[str, Any]
    frames: dict[int, FrameDigest] = field(default_factory=dict)
    switches: Sequence[IdSwitchEvent] | None = None
    """CLEAR's ID switches of the run (None without ground truth)."""
    fragmentations: Sequence[FragmentEvent] | None = None
    """CLEAR's fragmentations of the run (None without ground truth, or read from a recording)."""
    clouds: CloudStats | None = None
    """The depth-quality figures summed over the frames (None for a run without clouds)."""

    def add(self, frame: int, trace: FrameTrace) -> None:
        """Keep a frame's digest (a session sink calls this with each frame's trace)."""
        self.frames[frame] = FrameDigest.from_trace(frame, trace)
        if trace.clouds is not None:
            self.clouds = trace.clouds if self.clouds is None else self.clouds + trace.clouds


# --- the report ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CuePair:
    """The cue values of one (detection, track) pair in one stage; cues the stage lacks are absent."""

    stage: str
    det_row: int
    track_id: int
    cues: dict[str, float]


@dataclass(frozen=True)
class CueRow:
    """A detection's row of a stage's cost matrices in one run: the decision as the solver saw it."""

    run: str
    stage: str
    det_row: int
    track_ids: tuple[int, ...]
    cues: dict[str, tuple[float, ...]]
    gate: tuple[bool, ...]
    matched_track: int
    """The track this stage gave the detection, -1 for none."""


@dataclass(frozen=True)
class DetectionFacts:
    row: int
    box: tuple[float, float, float, float]
    score: float
    depth: float
    occlusion: float
    """DANC occlusion score."""
    occluder_row: int
    """The nearer detection behind the occlusion score, -1 for none."""
    track_ids: dict[str, int]
    """Run name -> the track the detection went to (-1 for none)."""


@dataclass(frozen=True)
class SwitchEvent:
    """One ID switch (CLEAR's) of one run, with the decision behind it and the other run's view."""

    run: str
    frame: int
    gt_id: int
    prev_track_id: int
    new_track_id: int
    prev_match_frame: int
    """Where gt_id was last matched, to prev_track_id (-1 unknown)."""
    only_in_run: bool
    """No switch of the same (frame, gt_id) in the other run."""
    det_row: int
    """The detection the new track took at the frame (-1 unknown)."""
    stage: str
    """What gave the detection to the new track: high, low, ocr (stages) or birth."""
    detection: DetectionFacts | None
    occluder: DetectionFacts | None
    chosen: CuePair | None
    """The detection with the new track in the deciding stage (None for a birth)."""
    previous: CuePair | None
    """The detection with the previous track, in the first stage holding both (None if none does)."""
    prev_track_alive: bool
    prev_track_took: int
    """The detection the previous track took at the frame, -1 for none."""
    new_track: TrackFacts | None
    prev_track: TrackFacts | None
    other_run: str
    other_track_id: int
    """The track the other run gave the same detection, -1 for none."""
    other_stage: str
    other_chosen: CuePair | None
    other_switches: tuple[tuple[int, int, int], ...]
    """The other run's switches of the same GT id, (frame, previous track, new track): often the same
    change of track a few frames apart, which (frame, gt_id) matching counts as two events."""
    divergence_frame: int | None
    """See the module docstring."""
    decision_rows: tuple[CueRow, ...]
    """The detection's cost-matrix rows in each stage that saw it, this run's first, then the other's."""
    cause: SwitchCause | None = None
    """Why it happened (grasp_viewer.triage.switch_causes.explain_switches fills it in)."""

    @property
    def key(self) -> tuple[int, int]:
        return self.frame, self.gt_id


@dataclass(frozen=True)
class Divergence:
    """A streak of consecutive frames in which the runs disagree about detections that go to the same
    pair of tracks (track ids per run, -1 where a run leaves the detection unassigned)."""

    first_frame: int
    last_frame: int
    frames: int
    track_ids: dict[str, int]


@dataclass(frozen=True)
class RunSummary:
    name: str
    config: Mapping[str, Any]
    frames: int
    idsw: int | None
    """CLEAR's IDSW (None without ground truth)."""
    events: tuple[SwitchEvent, ...]
    clouds: CloudStats | None = None
    """The run's depth-quality figures (None for a run without clouds)."""
    fragments: tuple[ExplainedFragment, ...] | None = None
    """The run's fragmentations with their causes (grasp_viewer.triage.fragment_causes; None when unknown)."""


@dataclass(frozen=True)
class DiffReport:
    sequence: str
    runs: dict[str, RunSummary]
    """The two runs, in the order given."""
    only_in: dict[str, tuple[SwitchEvent, ...]]
    divergences: tuple[Divergence, ...]
    divergence_frames: tuple[int, ...]
    """The frames with at least one detection the runs disagree about."""
    divergence_basis: DivergenceBasis
    frames_compared: int

    @property
    def has_gt(self) -> bool:
        return all(r.idsw is not None for r in self.runs.values())

    @property
    def first_divergence(self) -> int | None:
        return self.divergence_frames[0] if self.divergence_frames else None

    def config_differences(self) -> dict[str, dict[str, Any]]:
        """Config field -> run -> value, for the fields where the runs differ."""
        first, second = self.runs.values()
        keys = sorted(set(first.config) | set(second.config))
        return {
            k: {first.name: first.config.get(k), second.name: second.config.get(k)}
            for k in keys
            if first.config.get(k) != second.config.get(k)
        }

    def to_json(self) -> dict[str, Any]:
        """JSON-ready: NaN becomes null, tuples lists."""
        return _plain(
            {
                "sequence": self.sequence,
                "has_gt": self.has_gt,
                "frames_compared": self.frames_compared,
                "runs": {
                    name: {
                        "idsw": run.idsw,
                        "frames": run.frames,
                        "config": dict(run.config),
                        "events": [asdict(e) for e in run.events],
                        "depth_quality": None if run.clouds is None else run.clouds.summary(),
                        "fragmentations": None
                        if run.fragments is None
                        else [
                            {**asdict(f.event), "gap": f.gap, "cause": f.cause, "reasons": dict(f.reasons)}
                            for f in run.fragments
                        ],
                    }
                    for name, run in self.runs.items()
                },
                "only_in": {name: [asdict(e) for e in events] for name, events in self.only_in.items()},
                "config_differences": self.config_differences(),
                "divergence_basis": self.divergence_basis,
                "first_divergence": self.first_divergence,
                "divergence_frames": self.divergence_frames,
                "divergences": [asdict(d) for d in self.divergences],
            }
        )


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float | np.floating):
        return None if not math.isfinite(value) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


# --- ground truth -> detections -----------------------------------------------------------------------
ObjectDetections = Mapping[int, Mapping[int, int]]
"""frame -> GT id -> the detection row of that object."""


def gt_detections(
    gt: GroundTruth,
    frames: Mapping[int, FrameDigest],
    benchmark: Benchmark | str | None = None,
    sequence_name: str = "",
) -> dict[int, dict[int, int]]:
    """Each evaluated GT object's detection per frame (see the module docstring). Evaluated: the rows
    the benchmark's CLEAR keeps (consider flag set; outside MOT15, pedestrians only)."""
    rules = infer_benchmark(sequence_name, gt) if benchmark is None else parse_benchmark(benchmark)
    kept = gt.consider.astype(np.int64) != 0
    if rules != Benchmark.MOT15:
        kept &= gt.classes == PEDESTRIAN
    out: dict[int, dict[int, int]] = {}
    for frame, digest in frames.items():
        rows = np.flatnonzero(kept & (gt.frames == frame))
        if rows.size == 0 or digest.boxes.shape[0] == 0:
            continue
        xywh = gt.boxes[rows]
        boxes = np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1)
        overlap = iou2d(boxes, digest.boxes[:, :4])
        gt_index, det_rows = linear_sum_assignment(overlap, maximize=True)
        good = overlap[gt_index, det_rows] >= GT_MATCH_IOU
        pairs = zip(gt_index[good], det_rows[good], strict=True)
        out[frame] = {int(gt.ids[rows[g]]): int(d) for g, d in pairs}
    return out


# --- the comparison -----------------------------------------------------------------------------------
@dataclass
class _Agreement:
    """Per frame, per detection row: whether the runs agree about it (see the module docstring)."""

    agrees: dict[int, np.ndarray]
    disagreements: list[tuple[int, int, int]]
    """(frame, track in the first run, track in the second run) for each disagreement, frame order."""


def _agreement(first: RunDigest, second: RunDigest, frames: Sequence[int]) -> _Agreement:
    pairs_first: dict[int, int] = {}
    pairs_second: dict[int, int] = {}
    agrees: dict[int, np.ndarray] = {}
    disagreements: list[tuple[int, int, int]] = []
    for frame in frames:
        a_ids, b_ids = first.frames[frame].taken.track_ids, second.frames[frame].taken.track_ids
        agree = np.ones(a_ids.shape[0], bool)
        for row, (a, b) in enumerate(zip(a_ids.tolist(), b_ids.tolist(), strict=True)):
            if a >= 0 and b >= 0 and a not in pairs_first and b not in pairs_second:
                pairs_first[a], pairs_second[b] = b, a
            if (a < 0) != (b < 0) or (a >= 0 and pairs_first.get(a) != b):
                agree[row] = False
                disagreements.append((frame, a, b))
        agrees[frame] = agree
    return _Agreement(agrees, disagreements)


def _divergences(agreement: _Agreement, frames: Sequence[int], names: tuple[str, str]) -> list[Divergence]:
    """Group disagreements by their pair of tracks into streaks of consecutive compared frames."""
    position = {f: i for i, f in enumerate(frames)}
    open_spans: dict[tuple[int, int], list[int]] = {}
    spans: list[tuple[tuple[int, int], list[int]]] = []
    for frame, a, b in agreement.disagreements:
        span = open_spans.get((a, b))
        if span is not None and position[frame] - position[span[-1]] <= 1:
            if span[-1] != frame:
                span.append(frame)
            continue
        span = [frame]
        open_spans[(a, b)] = span
        spans.append(((a, b), span))
    out = [Divergence(span[0], span[-1], len(span), {names[0]: a, names[1]: b}) for (a, b), span in spans]
    return sorted(out, key=lambda d: (d.first_frame, d.last_frame, tuple(d.track_ids.values())))


def _cue_pair(row: int, track_id: int, stages: Iterable[StageTrace]) -> CuePair | None:
    """The pair's cue values in the first of `stages` that holds both."""
    for stage in stages:
        rows = np.flatnonzero(stage.det_rows == row)
        cols = np.flatnonzero(stage.track_ids == track_id)
        if rows.size and cols.size:
            i, j = int(rows[0]), int(cols[0])
            return CuePair(stage.name, row, track_id, {k: float(v[i, j]) for k, v in _ordered(stage.cues)})
    return None


_CUE_ORDER = {name: i for i, name in enumerate(CUE_LABELS)}


def _ordered(cues: Mapping[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """The cues in display order (unknown names last)."""
    return sorted(cues.items(), key=lambda kv: _CUE_ORDER.get(kv[0], len(_CUE_ORDER)))


def _decision_pair(digest: FrameDigest, row: int) -> CuePair | None:
    """The detection with the track it went to, in the stage that decided (None: birth or unassigned)."""
    stage = next((s for s in digest.stages if s.name == digest.taken.decided_by[row]), None)
    return None if stage is None else _cue_pair(row, int(digest.taken.track_ids[row]), [stage])


def _cue_rows(run: str, digest: FrameDigest, row: int) -> list[CueRow]:
    out = []
    for stage in digest.stages:
        hits = np.flatnonzero(stage.det_rows == row)
        if not hits.size:
            continue
        i = int(hits[0])
        matched = stage.matches[stage.matches[:, 0] == row, 1]
        out.append(
            CueRow(
                run=run,
                stage=stage.name,
                det_row=row,
                track_ids=tuple(int(t) for t in stage.track_ids),
                cues={k: tuple(float(x) for x in v[i]) for k, v in _ordered(stage.cues)},
                gate=tuple(bool(g) for g in stage.gate[i]),
                matched_track=int(matched[0]) if matched.size else -1,
            )
        )
    return out


def _detection(row: int, digests: Mapping[str, FrameDigest]) -> DetectionFacts:
    digest = next(iter(digests.values()))
    box = digest.boxes[row]
    return DetectionFacts(
        row=row,
        box=(float(box[0]), float(box[1]), float(box[2]), float(box[3])),
        score=float(box[4]),
        depth=float(digest.depth[row]),
        occlusion=float(digest.occlusion[row]),
        occluder_row=int(digest.occluder[row]),
        track_ids={name: int(d.taken.track_ids[row]) for name, d in digests.items()},
    )


def _object_rows(
    switch: IdSwitchEvent, run: RunDigest, frames: Sequence[int], objects: ObjectDetections | None
) -> Iterator[tuple[int, int]]:
    """(frame, detection row) of the switch's GT object at each frame up to the switch where it has a
    detection, latest first (lazily: the search stops where the streak does)."""
    new_row = run.frames[switch.frame].taken.row_of_track(switch.new_tracker_id)
    if new_row >= 0:
        yield switch.frame, new_row
    for frame in reversed(frames[: bisect.bisect_left(frames, switch.frame)]):
        if objects is not None:
            row = objects.get(frame, {}).get(switch.gt_id, -1)
        else:
            row = run.frames[frame].taken.row_of_track(switch.prev_tracker_id)
        if row >= 0:
            yield frame, row


def _divergence_frame(rows: Iterable[tuple[int, int]], agreement: _Agreement) -> int | None:
    """rows: (frame, detection of the object), latest first."""
    start = None
    for frame, row in rows:
        if not agreement.agrees[frame][row]:
            start = frame
        elif start is not None:
            break
    return start


def _event(
    switch: IdSwitchEvent,
    run: RunDigest,
    other: RunDigest,
    only: bool,
    frames: Sequence[int],
    agreement: _Agreement,
    objects: ObjectDetections | None,
) -> SwitchEvent:
    digest, other_digest = run.frames[switch.frame], other.frames[switch.frame]
    row = digest.taken.row_of_track(switch.new_tracker_id)
    prev = switch.prev_tracker_id
    known = row >= 0
    both = {run.name: digest, other.name: other_digest}
    detection = _detection(row, both) if known else None
    occluded = detection is not None and detection.occluder_row >= 0
    occluder = _detection(detection.occluder_row, both) if occluded else None
    return SwitchEvent(
        run=run.name,
        frame=switch.frame,
        gt_id=switch.gt_id,
        prev_track_id=prev,
        new_track_id=switch.new_tracker_id,
        prev_match_frame=switch.prev_match_frame,
        only_in_run=only,
        det_row=row,
        stage=digest.taken.decided_by[row] if known else "",
        detection=detection,
        occluder=occluder,
        chosen=_decision_pair(digest, row) if known else None,
        previous=_cue_pair(row, prev, digest.stages) if known else None,
        prev_track_alive=prev in digest.tracks,
        prev_track_took=digest.taken.row_of_track(prev),
        new_track=digest.tracks.get(switch.new_tracker_id),
        prev_track=digest.tracks.get(prev),
        other_run=other.name,
        other_track_id=int(other_digest.taken.track_ids[row]) if known else -1,
        other_stage=other_digest.taken.decided_by[row] if known else "",
        other_chosen=_decision_pair(other_digest, row) if known else None,
        other_switches=tuple(
            (s.frame, s.prev_tracker_id, s.new_tracker_id)
            for s in other.switches or ()
            if s.gt_id == switch.gt_id
        ),
        divergence_frame=(
            _divergence_frame(_object_rows(switch, run, frames, objects), agreement) if known else None
        ),
        decision_rows=tuple(_cue_rows(run.name, digest, row) + _cue_rows(other.name, other_digest, row))
        if known
        else (),
    )


def compare_runs(
    first: RunDigest, second: RunDigest, sequence: str, objects: ObjectDetections | None = None
) -> DiffReport:
    """Compare two runs over the frames both have. objects: gt_detections() when the sequence has
    ground truth (else the divergence of a switch follows the switching run's previous track).

    Raises ValueError when the runs saw different detections at a frame (not the same perception).
    """
    frames = sorted(set(first.frames) & set(second.frames))
    for frame in frames:
        a, b = first.frames[frame].boxes, second.frames[frame].boxes
        if a.shape != b.shape or not np.array_equal(a, b):
            raise ValueError(f"the runs saw different detections at frame {frame} (not the same perception)")
    agreement = _agreement(first, second, frames)
    names = (first.name, second.name)
    summaries: dict[str, RunSummary] = {}
    only_in: dict[str, tuple[SwitchEvent, ...]] = {}
    compared = set(frames)
    for run, other in ((first, second), (second, first)):
        switches = [s for s in run.switches or () if s.frame in compared]
        other_keys = {(s.frame, s.gt_id) for s in other.switches or ()}
        events = tuple(
            _event(s, run, other, (s.frame, s.gt_id) not in other_keys, frames, agreement, objects)
            for s in switches
        )
        idsw = None if run.switches is None else len(events)
        summaries[run.name] = RunSummary(run.name, run.config, len(run.frames), idsw, events, run.clouds)
        only_in[run.name] = tuple(e for e in events if e.only_in_run)
    return DiffReport(
        sequence=sequence,
        runs=summaries,
        only_in=only_in,
        divergences=tuple(_divergences(agreement, frames, names)),
        divergence_frames=tuple(sorted({f for f, _, _ in agreement.disagreements})),
        divergence_basis="ground truth" if objects is not None else "tracks",
        frames_compared=len(frames),
    )
