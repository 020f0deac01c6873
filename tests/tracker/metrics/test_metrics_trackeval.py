"""Parity with real TrackEval on random cases: every field of every sequence and of COMBINED_SEQ.

TrackEval (PyPI `trackeval`, the MOTChallenge TrackEval) is the oracle, installed without its
dependencies (`pip install --no-deps trackeval==1.3.0`: they would pull a second OpenCV; the metrics and
the MOTChallenge dataset class need only numpy and scipy). Hypothesis writes MOT15, MOT17 and MOT20
style ground truth and tracker files in TrackEval's own layout; TrackEval's Evaluator reads them from
disk, and so does tracker.metrics (evaluation_layout + evaluate_layout), so reading, preprocessing and
every metric are compared, to 1e-12 for ratios and exactly for counts.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracker.metrics import COMBINED, SequenceMetrics, evaluate_layout, evaluation_layout

with contextlib.redirect_stdout(io.StringIO()):  # it prints a note about an optional extra at import
    trackeval = pytest.importorskip(
        "trackeval", reason="TrackEval is the oracle here: pip install --no-deps trackeval==1.3.0"
    )

TOLERANCE = 1e-12
INTEGER_FIELDS = {
    *trackeval.metrics.CLEAR({"PRINT_CONFIG": False}).integer_fields,
    *trackeval.metrics.Identity({"PRINT_CONFIG": False}).integer_fields,
    *trackeval.metrics.Count().integer_fields,
    "Frames",
}
TRACKER = "ours"
MOT17_CLASSES = [1, 1, 1, 1, 2, 7, 8, 12, 3, 6, 13]
"""Pedestrians mostly, the distractor classes (2, 7, 8, 12; MOT20 adds 6) and two that are neither."""


@st.composite
def sequence_case(draw: st.DrawFn, benchmark: str) -> dict[str, Any]:
    """Moving gt objects followed by tracker ids that miss frames, jitter, switch and collide, plus
    false positives: enough structure for matches, ID switches, fragmentations and distractors."""
    length = draw(st.integers(1, 8))
    gt, tracker = [], {}
    tracker_ids = st.integers(1, 6)
    for gt_id in range(1, draw(st.integers(0, 4)) + 1):
        first = draw(st.integers(1, length))
        last = draw(st.integers(first, length))
        x, y, w, h = (
            draw(st.integers(0, 30)),
            draw(st.integers(0, 30)),
            draw(st.integers(2, 10)),
            draw(st.integers(4, 16)),
        )
        vx, vy = draw(st.integers(-3, 3)), draw(st.integers(-2, 2))
        flag, cls = draw(st.sampled_from([1, 1, 1, 0])), draw(st.sampled_from(MOT17_CLASSES))
        follower, switch_to, switch_at = (
            draw(tracker_ids),
            draw(tracker_ids),
            draw(st.integers(first, last + 1)),
        )
        for frame in range(first, last + 1):
            bx, by = x + vx * (frame - first), y + vy * (frame - first)
            gt.append((frame, gt_id, bx, by, w, h, flag, cls))
            if draw(st.integers(0, 3)) == 0:
                continue  # missed in this frame
            track = follower if frame < switch_at else switch_to
            jitter = (draw(st.integers(-2, 2)), draw(st.integers(-2, 2)), draw(st.integers(-1, 1)))
            # One row per (frame, id), as TrackEval requires: a colliding id keeps its first box.
            tracker.setdefault((frame, track), (bx + jitter[0], by + jitter[1], w + jitter[2], h))
    for _ in range(draw(st.integers(0, 4))):
        frame, track = draw(st.integers(1, length)), draw(st.integers(1, 8))
        box = (
            draw(st.integers(0, 40)),
            draw(st.integers(0, 40)),
            draw(st.integers(1, 9)),
            draw(st.integers(1, 9)),
        )
        tracker.setdefault((frame, track), box)
    rows = [(frame, track, *box) for (frame, track), box in tracker.items()]
    return {"length": length, "gt": gt, "tracker": rows, "benchmark": benchmark}


@st.composite
def cases(draw: st.DrawFn) -> list[dict[str, Any]]:
    benchmark = draw(st.sampled_from(["MOT15", "MOT17", "MOT20"]))
    return draw(st.lists(sequence_case(benchmark), min_size=1, max_size=3))


def write_layout(root: Path, sequences: list[dict[str, Any]]) -> tuple[Path, Path]:
    """TrackEval's layout: GT/<SEQ>/{seqinfo.ini, gt/gt.txt} and trackers/ours/data/<SEQ>.txt."""
    gt_root, tracker_folder = root / "gt", root / "trackers" / TRACKER
    (tracker_folder / "data").mkdir(parents=True)
    for index, case in enumerate(sequences, start=1):
        name = f"{case['benchmark']}-{index:02d}"
        folder = gt_root / name
        (folder / "gt").mkdir(parents=True)
        (folder / "seqinfo.ini").write_text(
            f"[Sequence]\nname={name}\nimDir=img1\nframeRate=25\nseqLength={case['length']}\n"
            "imWidth=64\nimHeight=48\nimExt=.jpg\n"
        )
        mot15 = case["benchmark"] == "MOT15"
        (folder / "gt" / "gt.txt").write_text(
            "".join(
                f"{f},{i},{x},{y},{w},{h},{flag},-1,-1,-1\n"
                if mot15
                else f"{f},{i},{x},{y},{w},{h},{flag},{c},1\n"
                for f, i, x, y, w, h, flag, c in case["gt"]
            )
        )
        (tracker_folder / "data" / f"{name}.txt").write_text(
            "".join(f"{f},{i},{x},{y},{w},{h},1,-1,-1,-1\n" for f, i, x, y, w, h in case["tracker"])
        )
    # What TrackEval itself leaves in a tracker folder: it must not disturb either side.
    (tracker_folder / "pedestrian_summary.txt").write_text("HOTA DetA\n1 1\n")
    (tracker_folder / "pedestrian_detailed.csv").write_text("seq,HOTA\n")
    return gt_root, tracker_folder


def run_trackeval(gt_root: Path, tracker_folder: Path, benchmark: str) -> dict[str, dict[str, Any]]:
    """TrackEval's results per sequence (and COMBINED_SEQ): metric family -> field -> value."""
    sequences = sorted(p.name for p in gt_root.iterdir())
    lengths = {
        name: int((gt_root / name / "seqinfo.ini").read_text().split("seqLength=")[1].split()[0])
        for name in sequences
    }
    dataset = trackeval.datasets.MotChallenge2DBox(
        {
            "GT_FOLDER": str(gt_root),
            "TRACKERS_FOLDER": str(tracker_folder.parent),
            "OUTPUT_FOLDER": str(tracker_folder.parent.parent / "trackeval-output"),
            "TRACKERS_TO_EVAL": [TRACKER],
            "BENCHMARK": benchmark,
            "SPLIT_TO_EVAL": "train",
            "SKIP_SPLIT_FOL": True,
            "SEQ_INFO": lengths,
            "DO_PREPROC": True,
            "PRINT_CONFIG": False,
        }
    )
    evaluator = trackeval.Evaluator(
        {
            "USE_PARALLEL": False,
            "PRINT_RESULTS": False,
            "PRINT_CONFIG": False,
            "TIME_PROGRESS": False,
            "OUTPUT_SUMMARY": False,
            "OUTPUT_DETAILED": False,
            "PLOT_CURVES": False,
            "LOG_ON_ERROR": None,
            "BREAK_ON_ERROR": True,
        }
    )
    metrics = [
        trackeval.metrics.HOTA(),
        trackeval.metrics.CLEAR({"THRESHOLD": 0.5, "PRINT_CONFIG": False}),
        trackeval.metrics.Identity({"THRESHOLD": 0.5, "PRINT_CONFIG": False}),
    ]
    with contextlib.redirect_stdout(io.StringIO()):
        results, _ = evaluator.evaluate([dataset], metrics)
    per_sequence = results["MotChallenge2DBox"][TRACKER]
    return {name: per_sequence[name]["pedestrian"] for name in [*sequences, COMBINED]}


def assert_same(ours: SequenceMetrics, theirs: dict[str, dict[str, Any]], where: str) -> None:
    assert set(theirs) == {"HOTA", "CLEAR", "Identity", "Count"}
    for family, fields in theirs.items():
        for name, value in fields.items():
            label = f"{where} {family}.{name}"
            if isinstance(value, np.ndarray):
                np.testing.assert_allclose(ours.per_alpha[name], value, atol=TOLERANCE, rtol=0, err_msg=label)
                if name in ours:
                    assert ours[name] == pytest.approx(float(np.mean(value)), abs=TOLERANCE, rel=0), label
            elif name in INTEGER_FIELDS:
                assert ours[name] == value and isinstance(ours[name], int), label
            else:
                # TrackEval's early return for an empty side leaves some float fields as int 0.
                assert ours[name] == pytest.approx(float(value), abs=TOLERANCE, rel=0), label


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sequences=cases())
def test_every_field_equals_trackeval_on_random_cases(sequences: list[dict[str, Any]]) -> None:
    benchmark = sequences[0]["benchmark"]
    with tempfile.TemporaryDirectory() as temporary:
        gt_root, tracker_folder = write_layout(Path(temporary), sequences)
        theirs = run_trackeval(gt_root, tracker_folder, benchmark)
        layout = evaluation_layout(gt_root, tracker_folder)
        ours = evaluate_layout(layout, benchmark)
    assert [p.name for p in layout.ignored] == ["pedestrian_detailed.csv", "pedestrian_summary.txt"]
    assert sorted(ours.per_sequence) == sorted(name for name in theirs if name != COMBINED)
    for name, metrics in ours.per_sequence.items():
        assert_same(metrics, theirs[name], name)
        # The events behind TrackEval's counts: one per ID switch and one per fragmentation.
        assert (len(metrics.id_switches), len(metrics.fragmentations)) == (metrics["IDSW"], metrics["Frag"])
    assert_same(ours.combined, theirs[COMBINED], COMBINED)
    assert len(ours.combined.fragmentations) == ours.combined["Frag"]
