"""TrackEval-identical multi-object-tracking metrics: HOTA, CLEAR (with ID-switch events), Identity, Count.

evaluate_sequence() preprocesses one sequence as TrackEval's MotChallenge2DBox does for the benchmark and
computes every metric; combine_sequences() gives TrackEval's COMBINED_SEQ; id_switch_events() lists the
switches CLEAR counts; metrics_table() is the summary table the CLI prints.
"""

from tracker.metrics.clear import IdSwitchEvent
from tracker.metrics.combine import combine_sequences
from tracker.metrics.evaluate import SequenceMetrics, evaluate_sequence, id_switch_events
from tracker.metrics.hota import ALPHAS
from tracker.metrics.preprocess import Benchmark, infer_benchmark
from tracker.metrics.table import COMBINED, metrics_table

__all__ = [
    "ALPHAS",
    "COMBINED",
    "Benchmark",
    "IdSwitchEvent",
    "SequenceMetrics",
    "combine_sequences",
    "evaluate_sequence",
    "id_switch_events",
    "infer_benchmark",
    "metrics_table",
]
