"""Where a run's time goes: seconds per named stage, summed over frames with a lap timer.

The tracker keeps one StageTimes (`GraspTracker.stage_times`): each update starts the timer and closes a
lap at the end of each stage, so the laps of a frame add up to its update time. Perception keeps its own
per-component seconds (`Perception.stats`); `describe_seconds` prints either in one line.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass
class StageTimes:
    """Seconds per stage, in the order the stages first ran."""

    seconds: dict[str, float] = field(default_factory=dict)
    _last: float = field(default=0.0, repr=False)

    def start(self) -> None:
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Add the time since the last lap (or start) to `stage`."""
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now

    def aside(self, stage: str, started: float) -> None:
        """Count the time since `started` (a perf_counter reading) to `stage` instead of the running lap."""
        elapsed = time.perf_counter() - started
        self.seconds[stage] = self.seconds.get(stage, 0.0) + elapsed
        self._last += elapsed

    def clear(self) -> None:
        self.seconds = {}


def describe_seconds(seconds: Mapping[str, float], minimum: float = 0.0) -> str:
    """ "a 1.23 s, b 0.05 s" for the entries of at least `minimum` seconds, in their order."""
    return ", ".join(f"{name} {value:.2f} s" for name, value in seconds.items() if value >= minimum)


@dataclass
class RunTimings:
    """Where a run's wall time went: perception per component, the tracker per stage, the sinks."""

    computing: dict[str, float]
    """Seconds computing each perception component (detections, depth, masks, embeddings, prompts)."""
    reading: dict[str, float]
    """Seconds reading (and writing) each perception component in the cache."""
    tracker: dict[str, float]
    """Seconds per tracker stage, the segmenter answering its prompts left out (that is perception)."""
    sinks: float = 0.0
    """Seconds handing the traces to the sinks (the recording, a diff's digest)."""
    start_up: dict[str, float] = field(default_factory=dict)
    """Seconds spent once before the first frame (reading the ground truth, loading the compiled
    kernels), outside frames/s."""
    sink_images: float = 0.0
    """Of `sinks`, the seconds reading or rendering the frames' images for them (a full recording's): on
    a synthetic scene with cached perception, rendering its images is most of a full recording's time."""

    @classmethod
    def of(
        cls,
        perception: Mapping[str, tuple[float, float]],
        stages: Mapping[str, float],
        sinks: float,
        start_up: Mapping[str, float] | None = None,
    ) -> RunTimings:
        """From (computing, reading) seconds per perception component and the tracker's StageTimes; the
        tracker's "prompts" stage (asking the prompt cache and segmenting) less the segmenting is the
        prompt cache's reading time."""
        computing = {name: values[0] for name, values in perception.items()}
        reading = {name: values[1] for name, values in perception.items()}
        if "prompts" in stages:
            reading["prompts"] = max(0.0, stages["prompts"] - computing.get("prompts", 0.0))
        tracker = {name: value for name, value in stages.items() if name != "prompts"}
        return cls(computing, reading, tracker, sinks, dict(start_up or {}))

    def lines(self, minimum: float = 0.005) -> list[tuple[str, str]]:
        """(label, text) rows for a run's summary, the empty ones left out (entries under `minimum` s). The
        computing seconds are not among them: a run's first line gives those."""
        rows = [
            ("start-up", describe_seconds(self.start_up, minimum)),
            ("cache", describe_seconds(self.reading, minimum)),
            ("tracker", describe_seconds(self.tracker, minimum)),
            (
                "sinks",
                describe_seconds(
                    {"recording": self.sinks - self.sink_images, "its images": self.sink_images}, minimum
                ),
            ),
        ]
        return [(label, text) for label, text in rows if text]
