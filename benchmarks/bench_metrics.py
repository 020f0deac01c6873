"""TrackEval-identical evaluation time on TUD-Campus (printed, not asserted), against reading its files.

The baseline is parsing gt.txt and the reference OC-SORT results (what any evaluation needs first); then
evaluate_sequence (HOTA at 19 alphas, CLEAR, Identity, Count) on them. Best of --repeats, after a warm-up
run that pays the imports. Needs ../shared (the MOT15 sequence and the reference results).
Run: python benchmarks/bench_metrics.py [--shared ../shared] [--repeats 10]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tracker.io.mot import read_ground_truth, read_results, read_seqinfo
from tracker.metrics import evaluate_sequence


def best_ms(work, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        work()
        samples.append(1000.0 * (time.perf_counter() - started))
    return min(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    sequence = args.shared / "data" / "mot15" / "TUD-Campus"
    results_file = args.shared / "data" / "reference" / "ocsort" / "frcnn" / "TUD-Campus.txt"
    gt_file = sequence / "gt" / "gt.txt"
    info = read_seqinfo(sequence / "seqinfo.ini")
    gt, results = read_ground_truth(gt_file), read_results(results_file)
    evaluate_sequence(gt, results, info, "MOT15")  # warm-up: imports and caches
    read = best_ms(lambda: (read_ground_truth(gt_file), read_results(results_file)), args.repeats)
    evaluate = best_ms(lambda: evaluate_sequence(gt, results, info, "MOT15"), args.repeats)
    print(f"TUD-Campus: {info.length} frames, {len(gt.ids)} GT rows, {len(results.ids)} tracker rows")
    print(f"  read gt.txt + results (baseline) {read:7.1f} ms")
    print(f"  evaluate_sequence                {evaluate:7.1f} ms ({evaluate / read:.1f}x reading)")


if __name__ == "__main__":
    main()
