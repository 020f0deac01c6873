"""Synthetic renderer: determinism, exact depth, z-buffered masks, full-extent boxes, visibility, errors."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.geometry import backproject
from tests.helpers.masks import mask_pixels
from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.synthetic import SCENARIOS, load_scenario
from tracker.io.synthetic.body import pose_figure
from tracker.io.synthetic.render import NEAR_M, cast_ellipsoid
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.masks import box_pixel_bounds

FRAME = 25
"""A demo frame where walkers 2 and 4 are partly hidden behind walkers 1 and 3."""


@pytest.fixture(scope="module")
def demo() -> SyntheticSequence:
    return load_scenario("demo", frames=60)


def camera_ellipsoids(
    sequence: SyntheticSequence, person_id: int, frame: int
) -> tuple[np.ndarray, np.ndarray]:
    """Centres (K, 3) and inverse semi-axis matrices (K, 3, 3) of a figure, in the camera frame."""
    rig = sequence.scene.rig
    walker = next(w for w in sequence.scene.walkers if w.person_id == person_id)
    body = pose_figure(walker, frame - 1)
    return rig.to_camera(body.centres), np.linalg.inv(rig.rotation @ body.axes)


def test_two_renders_are_byte_identical(demo: SyntheticSequence) -> None:
    other = load_scenario("demo", frames=60)
    for frame in (1, FRAME):
        a, b = demo.frame(frame), other.frame(frame)
        assert a.image is not None and b.image is not None
        assert a.image.tobytes() == b.image.tobytes()
        assert a.depth.tobytes() == b.depth.tobytes()
        assert a.instance_ids.tobytes() == b.instance_ids.tobytes()
        assert demo.detections(frame).tobytes() == other.detections(frame).tobytes()
    assert load_scenario("demo", seed=1, frames=2).image(1).tobytes() != demo.image(1).tobytes()


def test_outputs_have_the_documented_types(demo: SyntheticSequence) -> None:
    rendered = demo.frame(FRAME)
    assert rendered.image is not None
    assert rendered.image.shape == (540, 960, 3) and rendered.image.dtype == np.uint8
    assert rendered.depth.shape == (540, 960) and rendered.depth.dtype == np.float32
    assert rendered.instance_ids.dtype == np.uint16
    assert np.isnan(rendered.depth[0]).all(), "the top row sees the sky: no depth"
    assert np.isfinite(rendered.depth[-1]).all()


def test_geometry_only_render_gives_the_same_ground_truth(demo: SyntheticSequence) -> None:
    fresh = load_scenario("demo", frames=60)
    shaded = demo.frame(FRAME).annotations
    geometry = fresh.annotations(FRAME)
    np.testing.assert_array_equal(shaded.ids, geometry.ids)
    np.testing.assert_array_equal(shaded.boxes, geometry.boxes)
    np.testing.assert_array_equal(shaded.visibility, geometry.visibility)


def test_back_projected_mask_pixels_lie_on_the_figure(demo: SyntheticSequence) -> None:
    rendered = demo.frame(FRAME)
    shape = rendered.depth.shape
    for person_id in rendered.annotations.ids:
        mask = rendered.mask(int(person_id))
        rows, cols = mask_pixels(mask, shape)
        points = backproject(rendered.depth, rows, cols, demo.camera).astype(np.float64)
        centres, inverses = camera_ellipsoids(demo, int(person_id), FRAME)
        # Distance from the unit sphere in each ellipsoid's own coordinates; the nearest part is the one hit.
        radius = np.linalg.norm(np.einsum("kij,nkj->nki", inverses, points[:, None, :] - centres), axis=2)
        assert np.abs(radius - 1.0).min(axis=1).max() < 1e-4
        # And no point is inside another part of the same figure (the first hit is the visible one).
        assert radius.min(axis=1).min() > 1.0 - 1e-4


def test_ground_depth_matches_the_analytic_plane(demo: SyntheticSequence) -> None:
    rendered = demo.frame(FRAME)
    rig, camera = demo.scene.rig, demo.camera
    rows, cols = np.nonzero(rendered.instance_ids[-60:] == 0)
    rows = rows + rendered.depth.shape[0] - 60
    pitch = np.radians(rig.pitch_deg)
    dv = (rows + 0.5 - camera.cy) / camera.fy
    # A ray (du, dv, 1) falls rig.height_m over t * (dv cos(pitch) + sin(pitch)).
    expected = rig.height_m / (dv * np.cos(pitch) + np.sin(pitch))
    np.testing.assert_allclose(rendered.depth[rows, cols], expected, rtol=1e-6)
    points = rig.to_world(backproject(rendered.depth, rows, cols, camera).astype(np.float64))
    assert np.abs(points[:, 2]).max() < 1e-4


def test_masks_follow_the_z_buffer(demo: SyntheticSequence) -> None:
    rendered = demo.frame(FRAME)
    annotations = rendered.annotations
    occluded_somewhere = False
    for person_id, box in zip(annotations.ids, annotations.boxes, strict=True):
        r0, r1, c0, c1 = box_pixel_bounds(box)
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, 540), min(c1, 960)
        centres, inverses = camera_ellipsoids(demo, int(person_id), FRAME)
        own = np.min(
            [
                cast_ellipsoid(c, n, (r0, r1, c0, c1), demo.camera)
                for c, n in zip(centres, inverses, strict=True)
            ],
            axis=0,
        )
        depth = rendered.depth[r0:r1, c0:c1]
        visible = rendered.instance_ids[r0:r1, c0:c1] == person_id
        np.testing.assert_array_equal(visible & ~np.isfinite(own), False)
        np.testing.assert_allclose(depth[visible], own[visible].astype(np.float32), rtol=1e-6)
        hidden = np.isfinite(own) & ~visible
        assert (depth[hidden] < own[hidden]).all(), "a hidden pixel shows something nearer"
        occluded_somewhere |= bool(hidden.any())
    assert occluded_somewhere, "the test frame should contain an occlusion"


def test_boxes_are_tight_full_extent_and_visibility_is_consistent(demo: SyntheticSequence) -> None:
    rendered = demo.frame(FRAME)
    annotations = rendered.annotations
    assert ((annotations.visibility >= 0) & (annotations.visibility <= 1)).all()
    np.testing.assert_allclose(
        annotations.visibility, annotations.visible_pixels / annotations.covered_pixels
    )
    assert annotations.visibility.min() < 0.9, "the far walkers are partly hidden"
    for person_id, box, visible in zip(
        annotations.ids, annotations.boxes, annotations.visible_pixels, strict=True
    ):
        rows, cols = np.nonzero(rendered.instance_ids == person_id)
        assert rows.size == visible
        assert (cols + 0.5 >= box[0]).all() and (cols + 0.5 <= box[2]).all()
        assert (rows + 0.5 >= box[1]).all() and (rows + 0.5 <= box[3]).all()
        # Heights in pixels are those of 1.6-1.9 m people at 5-12 m (f = 800 px).
        assert 100 < box[3] - box[1] < 320
    unoccluded = annotations.visibility == 1.0
    assert unoccluded.any()
    # A fully visible person inside the image is tight to its pixels: the box ends within a pixel.
    k = int(np.flatnonzero(unoccluded & (annotations.boxes[:, 0] > 0) & (annotations.boxes[:, 2] < 960))[0])
    rows, cols = np.nonzero(rendered.instance_ids == annotations.ids[k])
    box = annotations.boxes[k]
    assert cols.min() + 0.5 - box[0] < 1.0 and box[2] - cols.max() - 0.5 < 1.0
    assert rows.min() + 0.5 - box[1] < 1.0 and box[3] - rows.max() - 0.5 < 1.0


def test_ground_truth_covers_every_frame() -> None:
    sequence = load_scenario("crossing", frames=5)
    gt = sequence.ground_truth
    assert set(gt.frames.tolist()) == {1, 2, 3, 4, 5}
    assert (gt.boxes[:, 2:] > 0).all() and (gt.consider == 1).all() and (gt.classes == 1).all()
    assert sequence.source == "scenario:crossing" and sequence.info.length == 5


def test_description_names_the_layout(demo: SyntheticSequence) -> None:
    description = demo.describe()
    assert description == load_scenario("demo", frames=60).describe()
    assert description["scene"] != load_scenario("demo", frames=61).describe()["scene"]
    assert description["scene"] != load_scenario("crossing", frames=60).describe()["scene"]
    assert load_scenario("demo", seed=5, frames=60).describe()["scene"] == description["scene"]


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_renders(name: str) -> None:
    sequence = load_scenario(name, frames=2)
    rendered = sequence.frame(2)
    assert rendered.annotations.ids.size >= 2
    assert rendered.image is not None and rendered.image.std() > 10


def test_bad_input_is_an_input_error(demo: SyntheticSequence) -> None:
    with pytest.raises(InputError, match="known scenarios: demo, crossing"):
        load_scenario("nope")
    for frame in (0, 61, -1):
        with pytest.raises(InputError, match=r"out of range 1\.\.60"):
            demo.image(frame)
    with pytest.raises(InputError, match="not an integer"):
        demo.frame(1.5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="at least 1"):
        load_scenario("demo", frames=0)


def numpy_hits(
    centre: np.ndarray,
    inverse_axes: np.ndarray,
    window: tuple[int, int, int, int],
    camera: Camera,
    near: float = NEAR_M,
) -> np.ndarray:
    """The ray-ellipsoid depth as whole-window numpy expressions (the renderer's arithmetic before its
    compiled loop): the definition the compiled loop must reproduce to the bit."""
    row0, row1, col0, col1 = window
    du = ((np.arange(col0, col1, dtype=np.float64) + 0.5 - camera.cx) / camera.fx)[None, :]
    dv = ((np.arange(row0, row1, dtype=np.float64) + 0.5 - camera.cy) / camera.fy)[:, None]
    n0, n1, n2 = inverse_axes[:, 0], inverse_axes[:, 1], inverse_axes[:, 2]
    f = inverse_axes @ centre
    a = (
        (n0 @ n0) * du * du
        + (n1 @ n1) * dv * dv
        + 2.0 * (n0 @ n1) * du * dv
        + 2.0 * (n0 @ n2) * du
        + 2.0 * (n1 @ n2) * dv
        + n2 @ n2
    )
    b = (n0 @ f) * du + (n1 @ f) * dv + n2 @ f
    discriminant = b * b - a * (f @ f - 1.0)
    with np.errstate(invalid="ignore"):
        t = (b - np.sqrt(discriminant)) / a
    return np.where((discriminant >= 0.0) & (t > near), t, np.inf)


def test_the_compiled_ray_cast_equals_the_numpy_expressions_to_the_bit(demo: SyntheticSequence) -> None:
    # Every part of every figure over a few frames (hits, misses at the rims), and random ellipsoids
    # straddling the near plane (hits nearer than NEAR_M are dropped) and behind the camera.
    cases = []
    for frame in (1, FRAME, 60):
        for walker in demo.scene.walkers:
            centres, inverses = camera_ellipsoids(demo, walker.person_id, frame)
            bounds = np.array([0, 540, 0, 960])
            cases += [(c, n, demo.camera, bounds) for c, n in zip(centres, inverses, strict=True)]
    rng = np.random.default_rng(7)
    camera = Camera(300.0, 280.0, 40.5, 30.25)
    for _ in range(60):
        axes = rng.normal(size=(3, 3)) * rng.uniform(0.02, 0.5)
        centre = rng.normal(size=3) * [0.3, 0.3, 0.2] + [0.0, 0.0, rng.choice([-0.5, 0.04, 0.3, 3.0])]
        cases.append((centre, np.linalg.inv(axes), camera, np.array([-5, 60, -3, 80])))
    hits = near = 0
    for centre, inverse, cam, (r0, r1, c0, c1) in cases:
        window = (int(r0), int(r1), int(c0), int(c1))
        expected = numpy_hits(centre, inverse, window, cam)
        got = cast_ellipsoid(centre, inverse, window, cam)
        assert got.dtype == np.float64 and got.shape == expected.shape
        assert np.array_equal(got, expected), "the compiled ray cast differs from the numpy expressions"
        hits += int(np.isfinite(got).sum())
        near += int(np.isfinite(numpy_hits(centre, inverse, window, cam, near=-np.inf)).sum()) - int(
            np.isfinite(got).sum()
        )
    assert hits > 10_000 and near > 0, "the cases should include hits and hits dropped at the near plane"
