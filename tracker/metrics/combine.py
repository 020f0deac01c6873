"""Combine sequences into TrackEval's COMBINED_SEQ.

TrackEval does not average the per-sequence scores. It sums the counts (HOTA_TP/FN/FP per alpha, CLEAR's
integer fields and MOTP_sum, IDTP/IDFN/IDFP, Count's fields) and recomputes every ratio from the sums;
HOTA's association scores AssA/AssRe/AssPr are averaged per alpha weighted by each sequence's HOTA_TP, and
LocA likewise (a TP-weighted mean of IoU).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tracker.metrics.clear import SUMMED_FIELDS, clear_from_counts
from tracker.metrics.count import FIELDS as COUNT_FIELDS
from tracker.metrics.evaluate import SequenceMetrics
from tracker.metrics.hota import ALPHAS, hota_from_counts, hota_summary
from tracker.metrics.identity import identity_from_counts


def combine_sequences(sequences: Sequence[SequenceMetrics]) -> SequenceMetrics:
    """COMBINED_SEQ of the given sequences; its id_switches and fragmentations are theirs, concatenated in
    the given order."""
    per_alpha = _combine_hota(sequences)
    clear_fields = clear_from_counts({name: _sum(sequences, name) for name in SUMMED_FIELDS})
    identity_fields = identity_from_counts(*(_sum(sequences, name) for name in ("IDTP", "IDFN", "IDFP")))
    count_fields = {name: _sum(sequences, name) for name in COUNT_FIELDS}
    fields = {**hota_summary(per_alpha), **clear_fields, **identity_fields, **count_fields}
    switches = tuple(event for sequence in sequences for event in sequence.id_switches)
    fragmentations = tuple(event for sequence in sequences for event in sequence.fragmentations)
    return SequenceMetrics(fields, per_alpha, switches, fragmentations)


def _combine_hota(sequences: Sequence[SequenceMetrics]) -> dict[str, np.ndarray]:
    def total(name: str) -> np.ndarray:
        return sum((s.per_alpha[name] for s in sequences), np.zeros(len(ALPHAS)))

    def tp_weighted(name: str) -> np.ndarray:
        return sum((s.per_alpha[name] * s.per_alpha["HOTA_TP"] for s in sequences), np.zeros(len(ALPHAS)))

    tp = total("HOTA_TP")
    weight = np.maximum(1.0, tp)
    return hota_from_counts(
        tp,
        total("HOTA_FN"),
        total("HOTA_FP"),
        tp_weighted("AssA") / weight,
        tp_weighted("AssRe") / weight,
        tp_weighted("AssPr") / weight,
        loc_sum=tp_weighted("LocA"),
    )


def _sum(sequences: Sequence[SequenceMetrics], name: str) -> float:
    return sum(s[name] for s in sequences)
