"""TrackEval-identical multi-object-tracking metrics: HOTA, CLEAR (with ID-switch and fragmentation
events), Identity, Count.

evaluate_sequence() preprocesses one sequence as TrackEval's MotChallenge2DBox does for the benchmark and
computes every metric; combine_sequences() gives TrackEval's COMBINED_SEQ; id_switch_events() lists the
switches CLEAR counts; metrics_table() is the summary table the CLI prints. evaluation_layout() and
evaluate_layout() evaluate a results folder against a ground-truth root as TrackEval lays them out;
check_ground_truth() checks ground truth before a run tracks.
"""

from tracker.metrics.clear import FragmentEvent, IdSwitchEvent
from tracker.metrics.combine import combine_sequences
from tracker.metrics.evaluate import SequenceMetrics, evaluate_sequence, id_switch_events
from tracker.metrics.folders import (
    EvaluationLayout,
    FolderMetrics,
    SequenceFiles,
    evaluate_layout,
    evaluation_layout,
    read_seqmap,
)
from tracker.metrics.hota import ALPHAS
from tracker.metrics.preprocess import Benchmark, check_ground_truth, infer_benchmark
from tracker.metrics.table import COMBINED, metrics_table

__all__ = [
    "ALPHAS",
    "COMBINED",
    "Benchmark",
    "EvaluationLayout",
    "FolderMetrics",
    "FragmentEvent",
    "IdSwitchEvent",
    "SequenceFiles",
    "SequenceMetrics",
    "check_ground_truth",
    "combine_sequences",
    "evaluate_layout",
    "evaluate_sequence",
    "evaluation_layout",
    "id_switch_events",
    "infer_benchmark",
    "metrics_table",
    "read_seqmap",
]
