"""Evaluate one sequence: preprocessing, then HOTA, CLEAR, Identity and Count, into a SequenceMetrics."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from tracker.io.mot import GroundTruth, SequenceInfo, TrackResults
from tracker.metrics.clear import NO_MATCHES, NO_OBJECTS, FragmentEvent, IdSwitchEvent, clear
from tracker.metrics.count import count
from tracker.metrics.hota import hota, hota_summary
from tracker.metrics.identity import identity
from tracker.metrics.preprocess import Benchmark, infer_benchmark, preprocess


@dataclass(frozen=True, eq=False)
class SequenceMetrics(Mapping[str, float]):
    """TrackEval's fields of one sequence (or a combination), as fractions: `metrics["HOTA"]`.

    Mapping keys are TrackEval's scalar field names (HOTA's arrays as their mean over alpha, as TrackEval
    reports them); integer fields (IDSW, CLR_TP, ...) are ints. `per_alpha` holds HOTA's 19-value arrays
    and its counts HOTA_TP/FN/FP; `id_switches` the events CLEAR counted (len == IDSW), in frame order;
    `fragmentations` likewise (len == Frag); `matches` CLEAR's (frame, gt id, tracker id) of every match;
    `present` the (frame, gt id) of every evaluated ground-truth box.
    """

    fields: Mapping[str, float]
    per_alpha: Mapping[str, np.ndarray]
    id_switches: tuple[IdSwitchEvent, ...] = field(default=())
    fragmentations: tuple[FragmentEvent, ...] = field(default=())
    matches: np.ndarray = field(default_factory=lambda: NO_MATCHES)
    present: np.ndarray = field(default_factory=lambda: NO_OBJECTS)

    def __getitem__(self, name: str) -> float:
        return self.fields[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.fields)

    def __len__(self) -> int:
        return len(self.fields)


def evaluate_sequence(
    gt: GroundTruth,
    results: TrackResults,
    info: SequenceInfo,
    benchmark: Benchmark | str | None = None,
) -> SequenceMetrics:
    """All metrics of one sequence, TrackEval-identical; benchmark None infers it (infer_benchmark)."""
    if benchmark is None:
        benchmark = infer_benchmark(info.name, gt)
    data = preprocess(gt, results, benchmark, info.length)
    per_alpha = hota(data)
    clear_result = clear(data)
    fields = {**hota_summary(per_alpha), **clear_result.fields, **identity(data), **count(data)}
    return SequenceMetrics(
        fields,
        per_alpha,
        tuple(clear_result.id_switches),
        tuple(clear_result.fragmentations),
        clear_result.matches,
        clear_result.present,
    )


def id_switch_events(
    gt: GroundTruth,
    results: TrackResults,
    benchmark: Benchmark | str | None = None,
    info: SequenceInfo | None = None,
) -> list[IdSwitchEvent]:
    """The ID switches CLEAR counts for `results` against `gt`, in frame order.

    benchmark None infers it from info's name and gt (infer_benchmark). Without info the sequence ends
    at the last frame with a row, which changes no switch (frames without boxes do not count).
    """
    if benchmark is None:
        benchmark = infer_benchmark(info.name if info is not None else "", gt)
    data = preprocess(gt, results, benchmark, info.length if info is not None else None)
    return clear(data).id_switches
