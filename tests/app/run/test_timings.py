"""Where a run's time goes: the tracker's stage laps, the perception's computing and cache time, the
sinks; in the run's outcome and its summary. Only that they are there and add up: no speed is asserted."""

from __future__ import annotations

import re
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from grasp_viewer.run.choices import PerceptionChoice
from grasp_viewer.run.providers import build_perception
from grasp_viewer.run.service import RunRequest, run_sequence, track
from grasp_viewer.support import progress
from tests.helpers.cli import run_cli
from tracker import timing
from tracker.config import GRASPTRACK, OCSORT
from tracker.io.sources import open_sequences
from tracker.timing import RunTimings, StageTimes, describe_seconds


def test_laps_add_up_and_asides_leave_the_lap(monkeypatch: pytest.MonkeyPatch) -> None:
    readings = iter([10.0, 11.0, 15.0, 17.0])  # start, lap a, aside b, lap a
    monkeypatch.setattr(timing, "time", SimpleNamespace(perf_counter=lambda: next(readings)))
    times = StageTimes()
    times.start()
    times.lap("a")  # 1 s
    times.aside("b", 12.0)  # 3 s since 12.0, taken out of the running lap
    times.lap("a")  # 17 - 11 - 3 = 3 s more
    assert times.seconds == {"a": 4.0, "b": 3.0}
    assert describe_seconds({"a": 1.234, "b": 0.001}, 0.005) == "a 1.23 s"


def test_the_prompt_stage_is_perception_and_its_lookup_is_cache_time() -> None:
    timings = RunTimings.of(
        {"masks": (2.0, 0.1), "prompts": (3.0, 0.0)}, {"measure": 1.0, "prompts": 3.5}, 0.5
    )
    assert timings.tracker == {"measure": 1.0}
    assert timings.computing == {"masks": 2.0, "prompts": 3.0}
    assert timings.reading["prompts"] == pytest.approx(0.5)
    labels = [label for label, _ in timings.lines()]
    assert labels == ["cache", "tracker", "sinks"]


def test_a_run_outcome_has_every_stage_and_component(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    (sequence,) = open_sequences("demo", frames=6)
    perception = build_perception(sequence, PerceptionChoice(), GRASPTRACK)
    outcome = run_sequence(RunRequest(sequence, GRASPTRACK, PerceptionChoice(), progress=False), perception)
    timings = outcome.timings
    assert timings is not None
    assert {"measure", "predict", "track clouds", "high", "low", "ocr", "births and deaths"} <= set(
        timings.tracker
    )
    assert {"detections", "depth", "masks", "prompts"} <= set(timings.computing)
    # The laps lie within the update, the segmenter answering the tracker's prompts set aside, so they
    # never add up to more than the tracker's time (an equality would depend on the machine's load).
    assert 0 < sum(timings.tracker.values()) <= outcome.tracker_seconds + 1e-6
    assert np.isfinite(list(timings.reading.values())).all()
    # The compiled kernels load before the first frame, outside the tracker's time.
    assert set(timings.start_up) == {"kernels"} and timings.start_up["kernels"] > 0


def test_a_run_without_depth_loads_no_kernels(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    (sequence,) = open_sequences("demo", frames=3)
    perception = build_perception(sequence, PerceptionChoice(), OCSORT)
    outcome = run_sequence(RunRequest(sequence, OCSORT, PerceptionChoice(), progress=False), perception)
    assert outcome.timings is not None and outcome.timings.start_up == {}


def test_reading_the_ground_truth_is_start_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A scenario renders its ground truth before the first frame (then reads it from the cache): time a
    user waits for, outside frames/s, so the summary says it, before the kernels as it happens."""
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    for _ in range(2):  # rendered, then read from the cache
        (sequence,) = open_sequences("crowd", frames=4)
        outcome = track(RunRequest(sequence, GRASPTRACK, PerceptionChoice(), progress=False))
        assert outcome.timings is not None
        assert list(outcome.timings.start_up) == ["ground truth", "kernels"]
        assert outcome.timings.start_up["ground truth"] > 0
        assert "ground truth" in dict(outcome.timings.lines(minimum=0.0))["start-up"]


def test_run_prints_the_time_per_stage(capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    args = ("run", "demo", "--frames", "30", "--no-record", "--no-progress", "--out", tmp_path)
    for _ in range(2):  # computing the perception, then reading it from the cache
        code, out, err = run_cli(capsys, *args)
        assert code == 0, err
        text = " ".join(out.split())
        assert "tracker measure " in text and " high " in text and "cache " in text


def test_a_slow_start_up_is_explained_and_a_quick_one_is_not(monkeypatch: pytest.MonkeyPatch) -> None:
    printed: list[str] = []
    said = threading.Event()

    def say(message: str) -> None:
        printed.append(message)
        said.set()

    monkeypatch.setattr(progress.stderr, "print", say)
    with progress.note_if_slow("quick", after_seconds=60.0):
        pass
    with progress.note_if_slow("slow", after_seconds=0.0):
        assert said.wait(30.0)  # the block is still running when the note comes
    with progress.note_if_slow("not asked for", after_seconds=0.0, enabled=False):
        pass
    assert len(printed) == 1 and "slow" in printed[0]


def test_the_recordings_images_are_counted_apart_from_writing_it() -> None:
    timings = RunTimings.of({}, {}, 2.0)
    timings.sink_images = 1.5
    assert dict(timings.lines())["sinks"] == "recording 0.50 s, its images 1.50 s"


def test_a_full_recording_says_how_long_its_images_took(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    args = ("run", "demo", "--frames", "4", "--record", "full", "--no-progress", "--out", tmp_path)
    for _ in range(2):  # the second run reads the perception from the cache
        code, out, err = run_cli(capsys, *args)
        assert code == 0, err
    # With the perception cached, the scenario's images are rendered for the recording alone.
    assert re.search(r"sinks +recording [0-9.]+ s, its images [0-9.]+ s", " ".join(out.split()))
