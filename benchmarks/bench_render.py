"""Render timings of the synthetic scenarios (printed; the demo budget is 15 s on a 2-core machine).

For each scenario: the wall time to render every frame in full (image, exact depth, instance ids, ground
truth), the per-frame mean, and the time of the geometry-only pass that ground truth and detections use.
Each scenario starts from a fresh sequence, so the backdrop's one-off ray cast is counted once.
Run: python benchmarks/bench_render.py [--scenarios demo crowd] [--frames N]
"""

from __future__ import annotations

import argparse
import time

from tracker.io.synthetic import SCENARIOS, load_scenario
from tracker.io.synthetic.render import Renderer

DEMO_BUDGET_S = 15.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="*", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--frames", type=int, default=None, help="frames per scenario (default: its own)")
    args = parser.parse_args()
    print(
        f"{'scenario':10s} {'frames':>6s} {'people':>6s} {'full s':>8s} {'ms/frame':>9s} {'geometry s':>11s}"
    )
    for name in args.scenarios:
        sequence = load_scenario(name, frames=args.frames)
        length = sequence.info.length
        start = time.perf_counter()
        for frame in range(1, length + 1):
            sequence.frame(frame)
        full = time.perf_counter() - start
        geometry_renderer = Renderer(sequence.scene, sequence.seed)
        start = time.perf_counter()
        for frame in range(1, length + 1):
            geometry_renderer.render(frame, shade=False)
        geometry = time.perf_counter() - start
        print(
            f"{name:10s} {length:6d} {len(sequence.scene.walkers):6d} {full:8.2f} "
            f"{1000.0 * full / length:9.1f} {geometry:11.2f}"
        )
        if name == "demo":
            verdict = "within" if full < DEMO_BUDGET_S else "OVER"
            print(f"{'':10s} demo: {full:.2f} s, {verdict} the {DEMO_BUDGET_S:.0f} s budget")


if __name__ == "__main__":
    main()
