"""The named scenarios: who walks where, seen by which camera, for how many frames.

Each builder takes the number of frames and returns a Scene. A scenario's layout (paths, looks) is part
of its definition and never changes with the run's seed, which drives only the noise (image, detections,
ReID); random layouts (crowd, dance) come from fixed layout seeds. The designed scenarios (demo,
crossing, approach) place their crossings with CameraRig.ground_x_at_column, so two walkers meet at a
chosen image column and time however far apart in depth they walk.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tracker.io.synthetic.paths import frame_times, lissajous_path, make_walker, polyline_walk
from tracker.io.synthetic.scene import CameraRig, FigureLook, Scene

STREET_RIG = CameraRig(width=960, height=540, focal_px=800.0, height_m=2.6, pitch_deg=10.0)
"""A camera on a pole at 2.6 m, 10 degrees down, about 62 degrees horizontal field of view."""
PLAZA_RIG = CameraRig(width=960, height=540, focal_px=800.0, height_m=3.0, pitch_deg=14.0)
"""A little higher and steeper, to see a dense crowd's depth range."""
FRAME_RATE = 30.0

_SHIRTS = (
    (0.80, 0.15, 0.12),
    (0.12, 0.35, 0.78),
    (0.95, 0.75, 0.10),
    (0.15, 0.60, 0.25),
    (0.55, 0.20, 0.65),
    (0.92, 0.92, 0.90),
    (0.95, 0.45, 0.10),
    (0.10, 0.65, 0.70),
    (0.35, 0.35, 0.38),
    (0.85, 0.40, 0.60),
)
_TROUSERS = (
    (0.12, 0.14, 0.25),
    (0.20, 0.18, 0.16),
    (0.30, 0.32, 0.35),
    (0.45, 0.38, 0.28),
    (0.08, 0.08, 0.09),
)
_SKIN = ((0.93, 0.76, 0.64), (0.80, 0.60, 0.45), (0.55, 0.38, 0.26), (0.36, 0.24, 0.16))
_HAIR = ((0.10, 0.07, 0.05), (0.35, 0.22, 0.10), (0.75, 0.62, 0.35), (0.20, 0.20, 0.20))


def random_look(rng: np.random.Generator, index: int) -> FigureLook:
    """A look with the index-th shirt colour (so neighbours differ) and seeded build and details."""
    return FigureLook(
        height_m=float(rng.uniform(1.58, 1.88)),
        width_scale=float(rng.uniform(0.88, 1.15)),
        shirt_rgb=_SHIRTS[index % len(_SHIRTS)],
        trousers_rgb=_TROUSERS[int(rng.integers(len(_TROUSERS)))],
        skin_rgb=_SKIN[int(rng.integers(len(_SKIN)))],
        hair_rgb=_HAIR[int(rng.integers(len(_HAIR)))],
        stripe_cycles=float(rng.choice([0.0, 3.0, 5.0, 8.0])),
        stripe_contrast=float(rng.uniform(0.25, 0.5)),
    )


def lateral_walk(
    rig: CameraRig,
    times: np.ndarray,
    forward_m: float,
    meet_column_px: float,
    meet_s: float,
    speed_mps: float,
    rightwards: bool,
) -> np.ndarray:
    """(T, 2) positions walking along X at depth Y = forward_m, at image column meet_column_px at meet_s."""
    x_meet = rig.ground_x_at_column(meet_column_px, forward_m)
    direction = 1.0 if rightwards else -1.0
    x = x_meet + direction * speed_mps * (times - meet_s)
    return np.stack([x, np.full_like(x, forward_m)], axis=1)


def same_image_speed(speed_mps: float, from_m: float, to_m: float) -> float:
    """Walking speed at depth to_m that crosses the image as fast as speed_mps does at depth from_m."""
    return speed_mps * to_m / from_m


def _demo(frames: int) -> Scene:
    """Three pairs 2-2.5 m apart in depth whose boxes overlap heavily while they pass.

    In the first two the far walker starts hidden behind the near one and slowly walks out from behind
    (15% faster in the image), so for a second or more it is seen only in part: low scores, misses, a
    crop that shows mostly the near walker. That is when a 2D tracker hands the near walker's track to
    the far walker's detections. In the third pair the near walker overtakes the far one.
    """
    rng = np.random.default_rng(101)
    rig, times = STREET_RIG, frame_times(frames, FRAME_RATE)
    plans = [
        # (depth m, column px where the pair overlaps, at time s, speed m/s, rightwards)
        (5.8, 240.0, 0.4, 1.15, True),
        (7.8, 240.0, 0.4, 1.15 * same_image_speed(1.15, 5.8, 7.8), True),
        (6.4, 740.0, 0.4, 1.1, False),
        (8.6, 740.0, 0.4, 1.15 * same_image_speed(1.1, 6.4, 8.6), False),
        (7.0, 420.0, 3.2, 1.2, True),
        (9.5, 420.0, 3.2, 0.82 * same_image_speed(1.2, 7.0, 9.5), True),
    ]
    walkers = tuple(
        make_walker(i + 1, random_look(rng, i), lateral_walk(rig, times, *plan))
        for i, plan in enumerate(plans)
    )
    return Scene("demo", rig, walkers, FRAME_RATE, frames)


def _crossing(frames: int) -> Scene:
    """Two pairs: a far walker (8.2 m) walking out from behind a near one (6 m), as in `demo`, and two
    walkers crossing in opposite directions at 7 m and 9.5 m."""
    rng = np.random.default_rng(102)
    rig, times = STREET_RIG, frame_times(frames, FRAME_RATE)
    plans = [
        (6.0, 260.0, 0.4, 1.2, True),
        (8.2, 260.0, 0.4, 1.15 * same_image_speed(1.2, 6.0, 8.2), True),
        (7.0, 600.0, 1.8, 1.3, False),
        (9.5, 600.0, 1.8, 1.3, True),
    ]
    walkers = tuple(
        make_walker(i + 1, random_look(rng, i), lateral_walk(rig, times, *plan))
        for i, plan in enumerate(plans)
    )
    return Scene("crossing", rig, walkers, FRAME_RATE, frames)


def _crowd(frames: int) -> Scene:
    """MOT20-like density: 50 people crossing a plaza in random straight lines, 6-26 m from the camera."""
    rng = np.random.default_rng(103)
    rig, times = PLAZA_RIG, frame_times(frames, FRAME_RATE)
    walkers = []
    for i in range(50):
        forward = float(rng.uniform(6.0, 26.0))
        half_width = 0.55 * forward
        start = np.array([rng.uniform(-half_width, half_width), forward])
        angle = float(rng.uniform(-math.pi, math.pi))
        # Mostly sideways walks, with some towards or away from the camera: squash the Y component.
        direction = np.array([math.cos(angle), 0.5 * math.sin(angle)])
        speed = float(rng.uniform(0.8, 1.7))
        path = polyline_walk(np.array([start, start + 10.0 * direction]), speed, times)
        walkers.append(make_walker(i + 1, random_look(rng, i), path))
    return Scene("crowd", rig, tuple(walkers), FRAME_RATE, frames)


def _dance(frames: int) -> Scene:
    """Eight dancers dressed alike in two rows, each on a fast Lissajous figure that keeps crossing others."""
    rng = np.random.default_rng(104)
    rig, times = STREET_RIG, frame_times(frames, FRAME_RATE)
    costume = FigureLook(
        height_m=1.7,
        width_scale=1.0,
        shirt_rgb=(0.78, 0.78, 0.80),
        trousers_rgb=(0.14, 0.14, 0.17),
        skin_rgb=_SKIN[1],
        hair_rgb=_HAIR[0],
        stripe_cycles=0.0,
        stripe_contrast=0.0,
    )
    walkers = []
    for i in range(8):
        row, column = divmod(i, 4)
        forward = 7.0 + 2.2 * row
        centre = (rig.ground_x_at_column(240.0 + 160.0 * column + 80.0 * row, forward), forward)
        look = dataclasses.replace(costume, height_m=float(rng.uniform(1.66, 1.74)))
        path = lissajous_path(
            centre,
            (float(rng.uniform(0.9, 1.6)), float(rng.uniform(0.6, 1.1))),
            (float(rng.uniform(0.35, 0.6)), float(rng.uniform(0.5, 0.9))),
            (float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0, 2 * math.pi))),
            times,
        )
        walkers.append(make_walker(i + 1, look, path, swing_deg=40.0))
    return Scene("dance", rig, tuple(walkers), FRAME_RATE, frames)


def _approach(frames: int) -> Scene:
    """Walks along the optical axis: two pairs pass each other in depth on nearly the same line of sight,
    one walking towards the camera and one away, so their boxes overlap while their depths swap."""
    rng = np.random.default_rng(105)
    rig, times = STREET_RIG, frame_times(frames, FRAME_RATE)
    paths = [
        polyline_walk(np.array([[-0.6, 15.0], [-0.4, 5.0]]), 1.6, times),
        polyline_walk(np.array([[0.1, 6.0], [0.4, 16.0]]), 1.5, times),
        polyline_walk(np.array([[3.2, 16.0], [1.8, 6.0]]), 1.4, times, offset_m=-0.5),
        polyline_walk(np.array([[1.6, 7.5], [3.6, 17.5]]), 1.3, times),
    ]
    walkers = tuple(make_walker(i + 1, random_look(rng, i), p) for i, p in enumerate(paths))
    return Scene("approach", rig, walkers, FRAME_RATE, frames)


@dataclass(frozen=True)
class ScenarioSpec:
    """A named scenario: what it shows and how to build its scene."""

    name: str
    description: str
    default_frames: int
    build: Callable[[int], Scene]
    """frames -> Scene."""

    def scene(self, frames: int | None = None) -> Scene:
        return self.build(self.default_frames if frames is None else frames)

    def at_size(self, width: int, height: int) -> ScenarioSpec:
        """The same scenario seen at another image size: the same view, its focal length scaled with the
        width (so people span the same share of the image); ValueError for another aspect ratio."""
        rig = self.scene(1).rig
        if width * rig.height != height * rig.width:
            raise ValueError(
                f"{width}x{height} is not the aspect ratio of {self.name} ({rig.width}x{rig.height})"
            )
        scale = width / rig.width

        def build(frames: int) -> Scene:
            scene = self.build(frames)
            seen = dataclasses.replace(
                scene.rig, width=width, height=height, focal_px=scene.rig.focal_px * scale
            )
            return dataclasses.replace(scene, rig=seen)

        return dataclasses.replace(self, build=build)


SCENARIOS: dict[str, ScenarioSpec] = {
    spec.name: spec
    for spec in (
        ScenarioSpec(
            "demo",
            "six walkers in three pairs 2-2.5 m apart in depth, passing with heavily overlapping boxes",
            120,
            _demo,
        ),
        ScenarioSpec(
            "crossing",
            "two pairs passing at 2-2.5 m depth separation: one walks out from behind, one crosses",
            90,
            _crossing,
        ),
        ScenarioSpec("crowd", "MOT20-like density: 50 people crossing a plaza 6-26 m away", 120, _crowd),
        ScenarioSpec(
            "dance",
            "eight near-identical dancers on fast curving paths (DanceTrack-like)",
            120,
            _dance,
        ),
        ScenarioSpec(
            "approach",
            "walkers towards and away from the camera passing on one line of sight",
            120,
            _approach,
        ),
    )
}
"""The scenarios by name; `demo` is the default."""
