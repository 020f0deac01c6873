"""Parity with TrackEval 1.3.0 on TUD-Campus: every field of the reference JSON and the ID-switch lists."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.shared_data import MOT15, REFERENCE
from tracker.io.mot import read_ground_truth, read_results, read_seqinfo
from tracker.metrics import ALPHAS, combine_sequences, evaluate_sequence, id_switch_events

SEQUENCE = MOT15 / "TUD-Campus"
CASES = {
    "frcnn": REFERENCE / "ocsort" / "frcnn" / "TUD-Campus.txt",
    "perturbed": REFERENCE / "trackeval" / "perturbed" / "TUD-Campus.txt",
}
TOLERANCE = 1e-9

pytestmark = [pytest.mark.shared("mot15", "TUD-Campus"), pytest.mark.shared("reference", "trackeval")]


def reference(case: str) -> dict:
    return json.loads((REFERENCE / "trackeval" / case / "TUD-Campus.json").read_text())


def reference_switches(case: str) -> list[tuple[int, ...]]:
    with (REFERENCE / "trackeval" / case / "TUD-Campus.idsw.csv").open() as handle:
        reader = csv.DictReader(handle)
        return [tuple(int(row[name]) for name in reader.fieldnames) for row in reader]


def evaluate(results_file: Path):
    gt = read_ground_truth(SEQUENCE / "gt" / "gt.txt")
    info = read_seqinfo(SEQUENCE / "seqinfo.ini")
    return evaluate_sequence(gt, read_results(results_file), info, "MOT15")


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_metric_field_equals_trackeval(case: str) -> None:
    expected = reference(case)["metrics"]
    metrics = evaluate(CASES[case])
    assert set(expected) <= set(metrics)
    for name, value in expected.items():
        assert metrics[name] == pytest.approx(value, abs=TOLERANCE, rel=0), name
        assert isinstance(metrics[name], int) == isinstance(value, int), name


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_per_alpha_value_equals_trackeval(case: str) -> None:
    expected = reference(case)["per_alpha"]
    metrics = evaluate(CASES[case])
    np.testing.assert_array_equal(ALPHAS, expected.pop("alphas"))
    assert expected
    for name, values in expected.items():
        np.testing.assert_allclose(metrics.per_alpha[name], values, atol=TOLERANCE, rtol=0, err_msg=name)


@pytest.mark.parametrize("case", sorted(CASES))
def test_id_switch_events_equal_trackeval_lists(case: str) -> None:
    expected = reference_switches(case)
    metrics = evaluate(CASES[case])
    events = [
        (e.frame, e.gt_id, e.prev_tracker_id, e.new_tracker_id, e.prev_match_frame)
        for e in metrics.id_switches
    ]
    assert events == expected
    assert len(events) == metrics["IDSW"]
    gt = read_ground_truth(SEQUENCE / "gt" / "gt.txt")
    assert list(metrics.id_switches) == id_switch_events(gt, read_results(CASES[case]))


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_matches_are_clears_own(case: str) -> None:
    """One (frame, gt id, tracker id) per true positive, each object at most once a frame; every ID switch
    is the object's tracker changing between its match frames, every fragmentation a gap in them."""
    metrics = evaluate(CASES[case])
    matches = metrics.matches
    assert matches.shape == (metrics["CLR_TP"], 3)
    assert len({(f, g) for f, g, _ in matches.tolist()}) == len(matches)
    covered = {(f, g): t for f, g, t in matches.tolist()}
    for switch in metrics.id_switches:
        assert covered[(switch.frame, switch.gt_id)] == switch.new_tracker_id
        assert covered[(switch.prev_match_frame, switch.gt_id)] == switch.prev_tracker_id
    for fragment in metrics.fragmentations:
        assert covered[(fragment.frame, fragment.gt_id)] == fragment.tracker_id
        assert (fragment.frame - 1, fragment.gt_id) not in covered
    # Every evaluated ground-truth box is present once; the matched ones are the matches, the rest misses.
    present = {(f, g) for f, g in metrics.present.tolist()}
    assert len(present) == len(metrics.present) == metrics["CLR_TP"] + metrics["CLR_FN"]
    assert set(covered) <= present
    gt = read_ground_truth(SEQUENCE / "gt" / "gt.txt")
    assert {g for _, g in present} <= set(gt.ids.tolist())


def test_combining_the_one_sequence_changes_nothing() -> None:
    metrics = evaluate(CASES["frcnn"])
    combined = combine_sequences([metrics])
    for name in metrics:
        assert combined[name] == pytest.approx(metrics[name], abs=1e-12), name
