"""Checks of a diff's counterfactuals, read off its JSON and its printed output: every switch has a verdict
per geometric cue, the run's own cue reproduces the run's decision, and the aggregates (the JSON's and
the printed sentence's) are the per-switch verdicts counted."""

from __future__ import annotations

import re
from collections import Counter

from tracker.counterfactual import VERDICTS
from tracker.trace import GEOMETRIC_CUE, GEOMETRIC_CUES

SENTENCE = re.compile(
    r"(\S+): of (\d+) switch(?:es)?, 2D IoU would have kept (\d+), mask IoU (\d+), voxel IoU (\d+) "
    r"\((\d+) by the mask alone, (\d+) by depth\)"
)


def check_counterfactuals(payload: dict, out: str) -> int:
    """Assert the counterfactuals of a `diff --json` payload and its stdout agree; the switches checked."""
    printed = {m[0]: [int(v) for v in m[1:]] for m in SENTENCE.findall(" ".join(out.split()))}
    checked = 0
    for name, run in payload["runs"].items():
        own = GEOMETRIC_CUE[run["config"]["association"]]
        events = run["events"]
        for event in events:
            verdicts = event["counterfactual"]
            assert set(verdicts) == set(GEOMETRIC_CUES), event
            assert set(verdicts.values()) <= set(VERDICTS), event
            assert verdicts[own] == "same", f"{name} frame {event['frame']}: its own cue says {verdicts[own]}"
        counts = run["counterfactuals"]
        assert counts["switches"] == len(events) == run["idsw"]
        for cue in GEOMETRIC_CUES:
            expected = Counter(e["counterfactual"][cue] for e in events)
            assert counts["verdicts"][cue] == {v: expected.get(v, 0) for v in VERDICTS}, cue
            assert sum(counts["verdicts"][cue].values()) == len(events)
        voxel_kept = [e for e in events if e["counterfactual"]["voxel_iou"] == "kept"]
        by_mask = sum(e["counterfactual"]["mask_iou"] == "kept" for e in voxel_kept)
        assert (counts["voxel_by_mask"], counts["voxel_by_depth"]) == (by_mask, len(voxel_kept) - by_mask)
        if events:
            kept = [counts["verdicts"][cue]["kept"] for cue in GEOMETRIC_CUES]
            assert printed[name] == [len(events), *kept, by_mask, len(voxel_kept) - by_mask]
        else:
            assert name not in printed
        checked += len(events)
    return checked
