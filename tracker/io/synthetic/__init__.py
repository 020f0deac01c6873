"""Synthetic scenarios: people-like figures walking over a ground plane, ray-cast with exact depth, masks,
ground truth and noisy detections, so the whole pipeline runs without data or weights and voxel-vs-2D
claims can be measured against known truth.

Modules: scene (camera rig, looks, walkers), paths (trajectories), body (the articulated figure),
shading (materials and backdrop), render (ray casting and z-buffer compositing), detections (the noise
model), scenarios (the named scenes), sequence (SyntheticSequence, load_scenario), export (MOT folder).
"""

from tracker.io.synthetic.scenarios import SCENARIOS, ScenarioSpec
from tracker.io.synthetic.sequence import DEFAULT_SCENARIO, SyntheticSequence, load_scenario

__all__ = ["DEFAULT_SCENARIO", "SCENARIOS", "ScenarioSpec", "SyntheticSequence", "load_scenario"]
