"""Each track's life as time spans (track_lives.py): `tracked` on the frames a detection updated it (its
birth included), `lost` while it coasts, ended the frame after its death; only changes are written."""

from __future__ import annotations

from pathlib import Path

import pytest
import rerun as rr

from grasp_viewer.recording.layout import life_path
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.walkers import TracedRun, traced_run
from tracker.decisions import decisions


@pytest.fixture(scope="module")
def run() -> TracedRun:
    return traced_run(frames=40)


def test_each_track_has_its_life_as_state_changes(run: TracedRun, tmp_path: Path) -> None:
    path = tmp_path / "lives.rrd"
    config = run.config.to_dict()
    with RecordingWriter(path, sequence=run.sequence, config=config, camera=run.camera, mode="light") as rec:
        for frame in run.frames:
            rec.log_frame(frame.index, frame.result.trace)
    changes: dict[int, list[tuple[int, str]]] = {}
    for chunk in rr.chunk.RrdReader(path).stream().filter(content="/tracks/**", is_static=False):
        if not chunk.entity_path.endswith("/life"):
            continue
        batch = chunk.to_record_batch()
        track_id = int(chunk.entity_path.split("/")[2])
        frames, states = batch.column("frame").to_pylist(), batch.column("StateChange:state").to_pylist()
        changes.setdefault(track_id, []).extend((f, s[0]) for f, s in zip(frames, states, strict=True))
    expected: dict[int, list[tuple[int, str]]] = {}
    state: dict[int, str] = {}
    for frame in run.frames:
        trace = frame.result.trace
        taken = set(decisions(trace).track_ids.tolist())
        now = {t.track_id: "tracked" if t.track_id in taken else "lost" for t in trace.tracks}
        now |= {e.track_id: "tracked" for e in trace.events if e.kind == "birth"}
        for track_id in sorted(state.keys() - now.keys()):
            expected.setdefault(track_id, []).append((frame.index, ""))
            del state[track_id]
        for track_id, value in now.items():
            if state.get(track_id) != value:
                expected.setdefault(track_id, []).append((frame.index, value))
                state[track_id] = value
    assert {t: sorted(c) for t, c in changes.items()} == expected
    assert any(c[-1] != ("", "lost") and c[-1][1] == "" for c in expected.values())  # a track died
    assert any(value == "lost" for c in expected.values() for _, value in c)  # one coasted a while
    # The lane's colours are static, once per track.
    styles = rr.chunk.RrdReader(path).stream().filter(content=life_path(1), is_static=True)
    assert [c.to_record_batch().column("StateConfiguration:values")[0].as_py() for c in styles] == [
        ["tracked", "lost"]
    ]
