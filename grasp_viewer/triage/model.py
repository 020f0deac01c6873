"""The diff's data model, in one place: what is kept of each frame of a run (FrameDigest, RunDigest), what
a comparison of two runs reports (DiffReport: per run a RunSummary with its ID switches, each a
SwitchEvent with the cue values behind it; the divergences between the runs), and why each switch and
fragmentation happened (SwitchCause, ExplainedFragment; their causes' names). Plain data: compare.py
fills it, switch_causes.py and fragment_causes.py explain it, the report and the console show it, and
`diff --json` writes it (DiffReport.to_json).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from tracker.cloud_stats import CloudStats
from tracker.counterfactual import VERDICTS, Verdict
from tracker.decisions import Decisions, decisions
from tracker.metrics import FragmentEvent, IdSwitchEvent
from tracker.stage_counts import StageCounts, add_counts, counts_of_trace
from tracker.trace import CUE_LABELS, GEOMETRIC_CUES, FrameTrace, StageTrace, TrackTrace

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
    stages: dict[str, StageCounts] = field(default_factory=dict)
    """Each stage's pair counts summed over the frames (tracker.stage_counts)."""
    matches: np.ndarray | None = None
    """CLEAR's (frame, gt id, track id) of every match: which track covered each object when (None without
    ground truth, or read from a recording)."""
    present: np.ndarray | None = None
    """CLEAR's (frame, gt id) of every evaluated ground-truth box (None like matches)."""

    def add(self, frame: int, trace: FrameTrace) -> None:
        """Keep a frame's digest (a session sink calls this with each frame's trace)."""
        self.frames[frame] = FrameDigest.from_trace(frame, trace)
        if trace.clouds is not None:
            self.clouds = trace.clouds if self.clouds is None else self.clouds + trace.clouds
        threshold = float(self.config.get("iou_threshold", 0.3))
        self.stages = add_counts(self.stages, counts_of_trace(trace.stages, threshold))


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
    """A detection as both runs saw it (the same row of the same perception) and where each run put it."""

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
    decision_frame: int
    """Where the new track took the object's detection, the first frame of its streak on the object up to
    the switch: the decision that made the switch. CLEAR counts the switch when the new track is first
    reported, which for a newborn track is min_hits frames later; the facts below are this frame's."""
    only_in_run: bool
    """No switch of the same (frame, gt_id) in the other run."""
    det_row: int
    """The detection the new track took at the decision frame (-1 unknown)."""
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
    counterfactual: Mapping[str, Verdict] = field(default_factory=dict)
    """Geometric cue -> where the detection would have gone had that cue decided the switching stage, on
    this run's own state at the frame (tracker.counterfactual: kept, same, other, unmatched, unknown)."""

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
    """The two runs' tracks (with three runs each divergence pairs the first run with another)."""

    def track_text(self, run: str) -> str:
        """The run's track for tables: its id, "none" where it left the detection unassigned, "–" for a
        run this divergence is not about."""
        if run not in self.track_ids:
            return "–"
        return str(self.track_ids[run]) if self.track_ids[run] >= 0 else "none"


@dataclass(frozen=True)
class CounterfactualCounts:
    """What the geometric cues would have done with a run's ID switches, each cue substituted in the
    switching stage on the run's own state (SwitchEvent.counterfactual), and what voxel IoU's kept
    switches owe to the mask alone (mask IoU keeps them too) and to depth (only voxel IoU keeps them)."""

    switches: int
    verdicts: Mapping[str, Mapping[str, int]]
    """Cue -> verdict (tracker.counterfactual.VERDICTS) -> switches."""
    voxel_by_mask: int
    """Switches voxel IoU would have kept that mask IoU would have kept too."""
    voxel_by_depth: int
    """Switches voxel IoU would have kept and mask IoU would not: what depth adds."""

    @classmethod
    def of(cls, events: Sequence[SwitchEvent]) -> CounterfactualCounts:
        verdicts = {
            cue: {v: sum(1 for e in events if e.counterfactual.get(cue) == v) for v in VERDICTS}
            for cue in GEOMETRIC_CUES
        }
        voxel_kept = [e for e in events if e.counterfactual.get("voxel_iou") == "kept"]
        by_mask = sum(1 for e in voxel_kept if e.counterfactual.get("mask_iou") == "kept")
        return cls(len(events), verdicts, by_mask, len(voxel_kept) - by_mask)

    def kept(self, cue: str) -> int:
        return self.verdicts[cue]["kept"]

    def sentence(self) -> str:
        """'of 12 switches, 2D IoU would have kept 1, mask IoU 3, voxel IoU 4 (3 by the mask alone, 1 by
        depth)'."""
        first, *rest = (f"{CUE_LABELS[cue]} {self.kept(cue)}" for cue in GEOMETRIC_CUES)
        label, count = first.rsplit(" ", 1)
        kept = ", ".join([f"{label} would have kept {count}", *rest])
        noun = "switch" if self.switches == 1 else "switches"
        return (
            f"of {self.switches} {noun}, {kept} ({self.voxel_by_mask} by the mask alone, "
            f"{self.voxel_by_depth} by depth)"
        )


@dataclass(frozen=True)
class RunSummary:
    """One run of a comparison: its config, how many frames it tracked, and its ID switches (each with the
    decision behind it and the other run's view) and fragmentations, with their causes."""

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
    stages: Mapping[str, StageCounts] = field(default_factory=dict)
    """Each stage's pair counts over the run's frames: what the stage's cue let through and matched."""
    matches: np.ndarray | None = None
    """CLEAR's (frame, gt id, track id) of every match (None when unknown): the identity timelines."""

    @property
    def counterfactuals(self) -> CounterfactualCounts:
        return CounterfactualCounts.of(self.events)


@dataclass(frozen=True)
class DiffReport:
    """Two runs on the same detections compared (compare.compare_runs): each run's summary, the ID switches
    only one run makes, and where and for how long the runs' assignments diverge. Everything `diff` prints,
    the report shows and `--json` writes (to_json) is read off this one object."""

    sequence: str
    runs: dict[str, RunSummary]
    """The two runs, in the order given."""
    only_in: dict[str, tuple[SwitchEvent, ...]]
    divergences: tuple[Divergence, ...]
    divergence_frames: tuple[int, ...]
    """The frames with at least one detection the runs disagree about."""
    divergence_basis: DivergenceBasis
    frames_compared: int
    present: np.ndarray | None = None
    """CLEAR's (frame, gt id) of every evaluated ground-truth box, the frames of the identity timelines
    (None when the runs' matches are unknown)."""

    @property
    def has_gt(self) -> bool:
        return all(r.idsw is not None for r in self.runs.values())

    @property
    def first_divergence(self) -> int | None:
        return self.divergence_frames[0] if self.divergence_frames else None

    def config_differences(self) -> dict[str, dict[str, Any]]:
        """Config field -> run -> value, for the fields where the runs differ."""
        runs = list(self.runs.values())
        keys = sorted(set().union(*(run.config for run in runs)))
        values = {k: {run.name: run.config.get(k) for run in runs} for k in keys}
        return {k: by_run for k, by_run in values.items() if len({repr(v) for v in by_run.values()}) > 1}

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
                        "stages": {name: asdict(counts) for name, counts in run.stages.items()},
                        "counterfactuals": asdict(run.counterfactuals),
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


ObjectDetections = Mapping[int, Mapping[int, int]]
"""frame -> GT id -> the detection row of that object."""


# --- causes -------------------------------------------------------------------------------------------
CAUSES = {
    "rebirth_after_gap": "re-birth after a gap longer than max_age",
    "missed_detections": "missed detections",
    "degenerate_cloud": "empty or degenerate cloud or mask",
    "wrong_ocr": "wrong OCR recovery",
    "low_score_stage": "decided in the low-score stage",
    "appearance_tipped": "appearance tipped the total against the geometric cue",
    "direction_tipped": "motion direction tipped the total against the geometric cue",
    "prediction_drift": "prediction drifted off the object",
    "crossing_similar_depth": "crossing at similar depth",
    "crossing_depth_separated": "crossing with depth separation",
    "crossing_unknown_depth": "crossing (no depth state)",
    "unexplained": "unexplained",
}
"""Cause id -> its name for people, in the order they are tested."""

CAUSE_CODES = {
    "rebirth_after_gap": "rebirth",
    "missed_detections": "missed",
    "degenerate_cloud": "degen",
    "wrong_ocr": "bad-ocr",
    "low_score_stage": "low",
    "appearance_tipped": "appear",
    "direction_tipped": "dir",
    "prediction_drift": "drift",
    "crossing_similar_depth": "x-same-d",
    "crossing_depth_separated": "x-sep-d",
    "crossing_unknown_depth": "x-no-d",
    "unexplained": "unexpl",
}
"""Cause id -> a code of at most 8 characters, for tables that must fit an 80-column terminal."""


@dataclass(frozen=True)
class SwitchCause:
    """Why an ID switch happened: one of CAUSES and the numbers behind it (switch_causes.classify)."""

    cause: str
    """A key of CAUSES."""
    detail: str
    """The numbers behind it, in one line."""

    @property
    def label(self) -> str:
        return CAUSES[self.cause]


REASONS = {
    "missed": "missed by the detector",
    "dropped": "detection below the score thresholds",
    "unassociated": "detected, not associated",
    "unreported": "track not reported (hit streak below min_hits)",
    "off_target": "reported box off the object",
    "counted_for_another": "track counted for another object",
}
"""Reason id -> its name for people, in the order they are tested."""


@dataclass(frozen=True)
class ExplainedFragment:
    """A fragmentation with the reason of each frame of its gap and the cause that sums them up."""

    event: FragmentEvent
    reasons: Mapping[str, int]
    """Reason id -> gap frames it explains."""

    @property
    def gap(self) -> int:
        """Frames the object went untracked."""
        return self.event.frame - self.event.prev_match_frame - 1

    @property
    def cause(self) -> str:
        """The reason of most gap frames (the first in REASONS order on a tie; "missed" for an empty gap,
        which only a frame without any reported track can make)."""
        if not self.reasons:
            return "missed"
        most = max(self.reasons.values())
        return next(reason for reason in REASONS if self.reasons.get(reason) == most)
