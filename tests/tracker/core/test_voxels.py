"""Voxel 3D IoU: hand values, a brute-force reference on random clouds, and properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracker.clouds import CloudSet
from tracker.voxels import (
    candidate_pairs,
    occupied_voxel_counts,
    voxel_indices,
    voxel_iou_matrix,
)


def brute_force_iou(a: np.ndarray, b: np.ndarray, size: float, grid: str) -> float:
    """Python sets of voxel tuples, the definition written out (slow, obviously right). The pair grid
    works in the points' float32, the global grid in float64, as the implementation documents."""
    if len(a) == 0 or len(b) == 0:
        return 0.0
    if grid == "pair":
        origin = np.minimum(a.min(axis=0), b.min(axis=0))
        va = {tuple(v) for v in np.floor((a - origin) / np.float32(size)).astype(int)}
        vb = {tuple(v) for v in np.floor((b - origin) / np.float32(size)).astype(int)}
    else:
        va = {tuple(v) for v in np.floor(a.astype(np.float64) / size).astype(int)}
        vb = {tuple(v) for v in np.floor(b.astype(np.float64) / size).astype(int)}
    return len(va & vb) / len(va | vb)


def cube_points(lo: tuple[float, float, float], hi: tuple[float, float, float], step: float) -> np.ndarray:
    axes = [np.arange(lo[i], hi[i] + 1e-9, step) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)


def test_identical_clouds_give_one_and_disjoint_give_zero() -> None:
    a = cube_points((0, 0, 5), (0.5, 1.7, 5.3), 0.05)
    far = a + np.array([3.0, 0.0, 0.0], np.float32)
    for grid in ("pair", "global"):
        m = voxel_iou_matrix([a], [a, far], 0.4, grid)
        assert m[0, 0] == 1.0 and m[0, 1] == 0.0


def test_known_partial_overlap() -> None:
    """Two slabs of points on an exact 0.1 lattice, 0.4 voxels anchored at their common min corner:
    A covers x in [0, 0.79] -> voxels 0, 1; B covers x in [0.4, 1.19] -> voxels 1, 2 (y, z one voxel).
    IoU = 1 / 3."""
    a = cube_points((0.0, 0.0, 0.0), (0.79, 0.3, 0.3), 0.1)
    b = cube_points((0.4, 0.0, 0.0), (1.19, 0.3, 0.3), 0.1)
    assert voxel_iou_matrix([a], [b], 0.4, "pair")[0, 0] == pytest.approx(1.0 / 3.0)
    assert brute_force_iou(a, b, 0.4, "pair") == pytest.approx(1.0 / 3.0)


def test_pair_grid_is_anchored_at_the_pairs_min_corner() -> None:
    """Shifting both clouds together by a non-multiple of the voxel size leaves the pair IoU unchanged;
    the global grid is not shift-invariant."""
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1.2, (500, 3)).astype(np.float32)
    b = a + np.array([0.25, 0.05, 0.1], np.float32)
    shift = np.array([0.13, 0.27, 0.31], np.float32)
    pair = voxel_iou_matrix([a], [b], 0.4, "pair")[0, 0]
    assert voxel_iou_matrix([a + shift], [b + shift], 0.4, "pair")[0, 0] == pytest.approx(pair, abs=1e-9)


def test_clouds_within_one_voxel_are_not_pruned() -> None:
    """Bounds 0.1 apart (less than a voxel) can share a voxel on the pair grid, so they are candidates."""
    a = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0]], np.float32)
    b = np.array([[0.35, 0.0, 0.0]], np.float32)
    ia, ib = candidate_pairs([a], [b], 0.4)
    assert ia.tolist() == [0] and ib.tolist() == [0]
    assert voxel_iou_matrix([a], [b], 0.4, "pair")[0, 0] == pytest.approx(brute_force_iou(a, b, 0.4, "pair"))


def test_empty_cloud_has_zero_iou() -> None:
    a = cube_points((0, 0, 0), (0.5, 0.5, 0.5), 0.1)
    empty = np.empty((0, 3), np.float32)
    assert voxel_iou_matrix([a, empty], [empty, a], 0.4).tolist() == [[0.0, 1.0], [0.0, 0.0]]
    assert voxel_iou_matrix([], [a], 0.4).shape == (0, 1)


clouds = st.lists(
    st.tuples(st.integers(0, 10_000), st.floats(0.05, 3.0), st.integers(1, 300)), min_size=1, max_size=5
).map(
    lambda specs: [
        (
            np.random.default_rng(seed).uniform(0, 1, (n, 3)) * spread
            + np.random.default_rng(seed + 1).uniform(-1, 1, 3)
        ).astype(np.float32)
        for seed, spread, n in specs
    ]
)


@given(clouds, clouds, st.sampled_from([0.1, 0.25, 0.4, 1.0]), st.sampled_from(["pair", "global"]))
@settings(max_examples=60, deadline=None)
def test_matches_brute_force_and_is_symmetric_in_unit_interval(a, b, size, grid) -> None:
    m = voxel_iou_matrix(a, b, size, grid)
    expected = np.array([[brute_force_iou(x, y, size, grid) for y in b] for x in a])
    np.testing.assert_allclose(m, expected, atol=1e-12)
    np.testing.assert_allclose(voxel_iou_matrix(b, a, size, grid), m.T, atol=1e-12)
    assert ((m >= 0) & (m <= 1)).all()


@pytest.mark.parametrize("path", ["swept", "by points", "sort"])
def test_each_path_matches_brute_force(monkeypatch: pytest.MonkeyPatch, path: str) -> None:
    """Forcing every pair through one way of counting (the grid swept, read at the points' cells, or the
    points' cells sorted) gives the definition's values."""
    if path == "by points":
        monkeypatch.setattr("tracker.voxels.SWEPT_CELLS_PER_POINT", 0)
    elif path == "sort":
        monkeypatch.setattr("tracker.voxels.MAX_GRID_CELLS", 1)
    else:
        monkeypatch.setattr("tracker.voxels.SWEPT_CELLS_PER_POINT", 1 << 40)
    rng = np.random.default_rng(11)
    a = [
        rng.uniform(0, 2.0, (200, 3)).astype(np.float32) + rng.uniform(-1, 1, 3).astype(np.float32)
        for _ in range(5)
    ]
    b = [c + rng.normal(0, 0.1, c.shape).astype(np.float32) for c in a]
    expected = np.array([[brute_force_iou(x, y, 0.25, "pair") for y in b] for x in a])
    np.testing.assert_allclose(voxel_iou_matrix(a, b, 0.25), expected, atol=1e-12)


def test_voxel_indices_are_unique_global_cells() -> None:
    cloud = np.array([[0.05, 0.05, 0.05], [0.1, 0.2, 0.3], [0.45, 0.0, -0.1]], np.float32)
    # The first two points share voxel (0, 0, 0); the third lies below z = 0 and right of x = 0.4.
    np.testing.assert_array_equal(voxel_indices(cloud, 0.4), [[0, 0, 0], [1, 0, -1]])


def test_occupancy_and_sort_paths_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pairs whose grid is too large to sweep take the sort path; forcing it gives the same IoU."""
    rng = np.random.default_rng(9)
    a = [rng.uniform(0, 2.5, (300, 3)).astype(np.float32) for _ in range(4)]
    b = [c + rng.normal(0, 0.1, c.shape).astype(np.float32) for c in a]
    expected = voxel_iou_matrix(a, b, 0.3)
    monkeypatch.setattr("tracker.voxels.MAX_GRID_CELLS", 1)
    np.testing.assert_array_equal(voxel_iou_matrix(a, b, 0.3), expected)


def test_a_far_outlier_is_counted_at_the_points_cells_with_the_same_answer() -> None:
    """One point 40 m away makes a pair's grid mostly empty cells (8 M for 1,000 points): it is not
    swept but read at its points' cells."""
    rng = np.random.default_rng(3)
    person = rng.uniform(0, 1, (500, 3)).astype(np.float32) * np.float32([0.5, 1.7, 0.3])
    outlier = np.vstack([person, [[40.0, 40.0, 40.0]]]).astype(np.float32)
    shifted = person + np.float32(0.07)
    m = voxel_iou_matrix([outlier, person], [shifted], 0.2)
    expected = [brute_force_iou(outlier, shifted, 0.2, "pair"), brute_force_iou(person, shifted, 0.2, "pair")]
    np.testing.assert_allclose(m[:, 0], expected, atol=1e-12)


lattice_frames = st.tuples(
    st.integers(0, 10_000), st.integers(1, 12), st.sampled_from([0.02, 0.05, 0.2, 0.4]), st.integers(1, 3)
)


@given(lattice_frames)
@settings(max_examples=40, deadline=None)
def test_tracker_like_clouds_match_brute_force(spec) -> None:
    """Clouds as the tracker builds them: people back-projected from one depth map, detections and the
    tracks' shifted boxes sharing pixels (identical points), lows that often tie, many pairs at once."""
    seed, people, size, stride = spec
    rng = np.random.default_rng(seed)
    height, width, focal = 120, 160, 150.0
    depth = np.full((height, width), 12.0, np.float32)
    boxes = []
    for _ in range(people):
        x0, y0 = rng.integers(0, width - 20), rng.integers(0, height - 40)
        w, h = rng.integers(6, 20), rng.integers(15, 40)
        depth[y0 : y0 + h, x0 : x0 + w] = rng.uniform(2, 10) + rng.normal(0, 0.05, (h, w))
        boxes.append((x0, y0, w, h))
    rows, cols = np.mgrid[0:height:stride, 0:width:stride]

    def cloud(x0, y0, w, h):
        inside = (cols >= x0) & (cols < x0 + w) & (rows >= y0) & (rows < y0 + h)
        z = depth[rows[inside], cols[inside]].astype(np.float64)
        u, v = cols[inside] + 0.5 - width / 2, rows[inside] + 0.5 - height / 2
        return np.stack([u * z / focal, v * z / focal, z], axis=1).astype(np.float32)

    dets = [cloud(*b) for b in boxes]
    tracks = [cloud(x0 + rng.integers(-3, 4), y0 + rng.integers(-3, 4), w, h) for x0, y0, w, h in boxes]
    m = voxel_iou_matrix(CloudSet.from_list(dets), CloudSet.from_list(tracks), size)
    expected = np.array([[brute_force_iou(d, t, size, "pair") for t in tracks] for d in dets])
    np.testing.assert_allclose(m, expected, atol=1e-12)


def own_grid_voxels(cloud: np.ndarray, size: float) -> int:
    """The definition written out: cells of floor((p - min corner) / size), float32 as the clouds."""
    if cloud.shape[0] == 0:
        return 0
    points = cloud.astype(np.float32)
    low = points.min(axis=0)
    return len({tuple(int(v) for v in (p - low) / np.float32(size)) for p in points})


@pytest.mark.parametrize("sort", [False, True])
@pytest.mark.parametrize("size", [0.02, 0.2, 0.4])
def test_occupied_voxel_counts_match_the_definition_on_every_path(
    size: float, sort: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Swept grids, a sparse one read at its points' cells, and (forced) every grid's cells sorted."""
    if sort:
        monkeypatch.setattr("tracker.voxels.MAX_GRID_CELLS", 1)
    rng = np.random.default_rng(7)
    person = rng.normal([0, 0, 8], [0.2, 0.5, 0.1], (3000, 3))
    strayed = np.vstack([person[:500], [[0.0, 0.0, 60.0]]])  # a point far behind: a sparse grid
    clouds = [person, np.empty((0, 3)), strayed, rng.normal([1, 0, 5], 0.05, (40, 3))]
    counts = occupied_voxel_counts(CloudSet.from_list([c.astype(np.float32) for c in clouds]), size)
    assert counts.tolist() == [own_grid_voxels(c, size) for c in clouds]
    assert counts[1] == 0 and counts[2] > 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_point_is_refused_before_the_compiled_loops(bad: float) -> None:
    """The kernels index their grids unchecked, so a cloud whose bounds are not finite never reaches them."""
    cloud = np.array([[0.0, 0.0, 5.0], [0.1, 0.2, 5.1], [0.0, bad, 5.0]], np.float32)
    person = np.array([[0.0, 0.0, 5.0], [0.3, 0.2, 5.2]], np.float32)
    with pytest.raises(ValueError, match="NaN or infinite"):
        occupied_voxel_counts(CloudSet.from_list([person, cloud]), 0.2)
    if np.isinf(bad):  # infinite bounds overlap every cloud's; NaN bounds overlap none (IoU 0)
        with pytest.raises(ValueError, match="NaN or infinite"):
            voxel_iou_matrix([cloud], [person], 0.2)
    else:
        assert voxel_iou_matrix([cloud], [person], 0.2)[0, 0] == 0.0
