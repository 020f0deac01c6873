"""Voxelisation of point clouds and the voxel 3D IoU matrix.

IoU = |A and B| / |A or B| over the sets of occupied voxels. The paper's grid is anchored per pair at
the min corner of both clouds (`grid="pair"`); `grid="global"` voxelises every cloud once on the grid
anchored at the origin (slightly different at voxel borders; faster only where most pairs overlap).
Pairs whose bounds, grown by one voxel, do not overlap cannot share a voxel and are 0 without being
voxelised.

On the pair grid a point's voxel depends on the pair's origin, so each candidate pair voxelises both of
its clouds: one visit per point per pair, which compiled loops do (`tracker.voxel_kernels`; 6x faster
than the fifteen or so whole-array numpy passes they replaced: 20.6 -> 3.1 ms for 50 x 50
full-resolution person clouds). Here the pairs' grids are set up, vectorised over pairs; the kernels
count, and numpy sorts the cells of the rare pair whose grid is too large to allocate.

Left out, with the figures behind it: voxelising a cloud once and reusing it across its pairs. On the
`crowd` scenario's tracker calls a point is in 1.16 candidate pairs on average (1.43 in a 1080p
50-person frame), so reuse could save at most 14-30% of the index arithmetic, and only where a cloud's
pairs share an origin; no per-cloud reduction (deduplicating points to voxels first) holds for every
origin, since a shifted origin moves the voxel borders through every densely sampled voxel.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from tracker.clouds import CloudSet

MAX_GRID_CELLS = 1 << 25
"""The most cells a pair's occupancy grid may have (one byte each, two grids); a pair with more sorts
its points' cell numbers instead."""
SWEPT_CELLS_PER_POINT = 2
"""A grid with at most this many cells per point of its pair is read back cell by cell; a sparser one
(a stray point far behind the person) is read at its points' cells, touching nothing else."""
AXIS_CELLS_LIMIT = 1 << 21
"""The most cells a pair grid may have on one axis, so that a flat cell number fits in int64."""
AXIS_BITS = 16
"""Bits per axis in packed voxel keys: +-32767 voxels per axis (13 km at 0.4 m voxels)."""
AXIS_LIMIT = (1 << (AXIS_BITS - 1)) - 1

Clouds = CloudSet | Sequence[np.ndarray]


def as_cloud_set(clouds: Clouds) -> CloudSet:
    return clouds if isinstance(clouds, CloudSet) else CloudSet.from_list(clouds)


def voxel_indices(cloud: np.ndarray, voxel_size: float) -> np.ndarray:
    """Unique occupied voxels (m, 3) int32 of a cloud on the global grid (centre (ijk + 0.5) * size)."""
    if cloud.shape[0] == 0:
        return np.empty((0, 3), np.int32)
    ijk = np.floor(cloud.astype(np.float64) / voxel_size).astype(np.int64)
    return _unpack(np.unique(_pack(ijk, None))).astype(np.int32)


def occupied_voxel_counts(clouds: Clouds, voxel_size: float) -> np.ndarray:
    """(N,) voxels each cloud occupies on its own grid, anchored at its min corner as voxel IoU's pair
    grids are (0 for an empty cloud); all clouds in one compiled call."""
    cloud_set = as_cloud_set(clouds)
    counts = np.zeros(len(cloud_set), np.int64)
    which = np.flatnonzero(cloud_set.sizes > 0)
    if not which.size:
        return counts
    size = np.float32(voxel_size)
    grids = _grids(cloud_set.lows[which], cloud_set.highs[which], size)
    columns, offsets = _kernel_clouds(cloud_set)
    # Each cloud paired with an empty one (all-zero offsets) on its own grid: the first count is its own.
    own, _, _ = _pair_counts((columns, offsets), (columns, np.zeros_like(offsets)), which, which, grids, size)
    counts[which] = own
    return counts


def _pack(ijk: np.ndarray, group: np.ndarray | None) -> np.ndarray:
    """Pack integer voxel coordinates (and a group id in the high bits) into one int64 key."""
    if np.abs(ijk).max(initial=0) > AXIS_LIMIT:
        raise ValueError(f"cloud spans more than {AXIS_LIMIT} voxels on an axis; is the voxel size right?")
    shifted = ijk + (1 << (AXIS_BITS - 1))
    key = (shifted[:, 0] << (2 * AXIS_BITS)) | (shifted[:, 1] << AXIS_BITS) | shifted[:, 2]
    return key if group is None else key | (group.astype(np.int64) << (3 * AXIS_BITS))


def _unpack(keys: np.ndarray) -> np.ndarray:
    mask = (1 << AXIS_BITS) - 1
    offset = 1 << (AXIS_BITS - 1)
    return (
        np.stack([(keys >> (2 * AXIS_BITS)) & mask, (keys >> AXIS_BITS) & mask, keys & mask], axis=1) - offset
    )


def candidate_pairs(clouds_a: Clouds, clouds_b: Clouds, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (ia, ib) of non-empty clouds whose bounds, grown by one voxel, overlap."""
    a, b = as_cloud_set(clouds_a), as_cloud_set(clouds_b)
    overlap = (
        (a.lows[:, None, :] <= b.highs[None, :, :] + voxel_size)
        & (b.lows[None, :, :] <= a.highs[:, None, :] + voxel_size)
    ).all(axis=2)
    overlap &= (a.sizes[:, None] > 0) & (b.sizes[None, :] > 0)
    return np.nonzero(overlap)


def voxel_iou_matrix(
    clouds_a: Clouds, clouds_b: Clouds, voxel_size: float, grid: Literal["pair", "global"] = "pair"
) -> np.ndarray:
    """(A, B) voxel IoU between two sets of (n, 3) clouds; an empty cloud has IoU 0 with everything."""
    a, b = as_cloud_set(clouds_a), as_cloud_set(clouds_b)
    result = np.zeros((len(a), len(b)))
    if not len(a) or not len(b):
        return result
    ia, ib = candidate_pairs(a, b, voxel_size)
    if ia.size == 0:
        return result
    if grid == "global":
        result[ia, ib] = _global_grid_iou(a, b, ia, ib, voxel_size)
    else:
        result[ia, ib] = _pair_grid_iou(a, b, ia, ib, voxel_size)
    return result


# --- global grid -----------------------------------------------------------------------------------
def _cloud_voxels(clouds: CloudSet, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Unique (cloud, voxel key) entries of every cloud: (cloud index, voxel key), sorted by cloud."""
    owner = np.repeat(np.arange(len(clouds)), clouds.sizes)
    ijk = np.floor(clouds.points.astype(np.float64) / voxel_size).astype(np.int64)
    packed = np.unique(_pack(ijk, owner))
    voxel_mask = (1 << (3 * AXIS_BITS)) - 1
    return packed >> (3 * AXIS_BITS), packed & voxel_mask


def _global_grid_iou(
    a: CloudSet, b: CloudSet, ia: np.ndarray, ib: np.ndarray, voxel_size: float
) -> np.ndarray:
    """IoU on the global grid for the candidate pairs, via an (object x voxel) incidence product."""
    import scipy.sparse as sp  # an ablation option: not worth its 0.2 s import in every command

    owner_a, voxels_a = _cloud_voxels(a, voxel_size)
    owner_b, voxels_b = _cloud_voxels(b, voxel_size)
    _, column = np.unique(np.concatenate([voxels_a, voxels_b]), return_inverse=True)
    n_cols = int(column.max()) + 1
    ones_a, ones_b = np.ones(owner_a.size), np.ones(owner_b.size)
    incidence_a = sp.csr_matrix((ones_a, (owner_a, column[: owner_a.size])), shape=(len(a), n_cols))
    incidence_b = sp.csr_matrix((ones_b, (owner_b, column[owner_a.size :])), shape=(len(b), n_cols))
    inter = np.asarray((incidence_a @ incidence_b.T)[ia, ib]).ravel()
    count_a = np.bincount(owner_a, minlength=len(a))[ia]
    count_b = np.bincount(owner_b, minlength=len(b))[ib]
    return inter / (count_a + count_b - inter)


# --- per-pair grid ---------------------------------------------------------------------------------
def _pair_grid_iou(a: CloudSet, b: CloudSet, ia: np.ndarray, ib: np.ndarray, voxel_size: float) -> np.ndarray:
    """IoU on per-pair grids anchored at each pair's min corner.

    Voxel indices are floor((p - origin) / voxel_size) in float32, the points' own precision: the
    origin is a point coordinate, so p - origin is non-negative and truncation is the floor.
    """
    size = np.float32(voxel_size)
    grids = _grids(np.minimum(a.lows[ia], b.lows[ib]), np.maximum(a.highs[ia], b.highs[ib]), size)
    count_a, count_b, both = _pair_counts(_kernel_clouds(a), _kernel_clouds(b), ia, ib, grids, size)
    return both / (count_a + count_b - both)


def _pair_counts(
    a: tuple[np.ndarray, np.ndarray],
    b: tuple[np.ndarray, np.ndarray],
    ia: np.ndarray,
    ib: np.ndarray,
    grids: tuple[np.ndarray, np.ndarray],
    size: np.float32,
) -> np.ndarray:
    """(3, n) occupied voxels of a[ia[k]], of b[ib[k]] and of both on grid k (origin, shape), for clouds
    given as the kernels read them: the compiled kernel, and numpy's sort for the pairs whose grid is too
    large to allocate."""
    from tracker import voxel_kernels  # numba loads in about 0.5 s: only when clouds are compared

    (columns_a, offsets_a), (columns_b, offsets_b), (origin, shape) = a, b, grids
    # Contiguous, as the kernel was compiled for: a strided view would load a second version.
    ia, ib = np.ascontiguousarray(ia, np.int64), np.ascontiguousarray(ib, np.int64)
    counts = voxel_kernels.pair_grid_counts(
        *a, *b, ia, ib, origin, shape, size, SWEPT_CELLS_PER_POINT, MAX_GRID_CELLS
    )
    for pair in np.flatnonzero(counts[0] < 0):  # pairs, not points: rare (a point metres astray)
        cells_a = _cell_numbers(
            columns_a[:, offsets_a[ia[pair]] : offsets_a[ia[pair] + 1]], origin[pair], shape[pair], size
        )
        cells_b = _cell_numbers(
            columns_b[:, offsets_b[ib[pair]] : offsets_b[ib[pair] + 1]], origin[pair], shape[pair], size
        )
        unique_a, unique_b = np.unique(cells_a), np.unique(cells_b)
        counts[:, pair] = (
            unique_a.size,
            unique_b.size,
            np.intersect1d(unique_a, unique_b, assume_unique=True).size,
        )
    return counts


def _cell_numbers(columns: np.ndarray, origin: np.ndarray, shape: np.ndarray, size: np.float32) -> np.ndarray:
    """int64 flat cells of (3, n) float32 points on a grid too large for the kernel's int32 cells: the
    kernel's arithmetic, (p - origin) / size in float32 truncated (the caller caps each axis at 2**21)."""
    i, j, k = ((columns - origin[:, None]) / size).astype(np.int64)
    return i + shape[0] * (j + shape[1] * k)


def _grids(lows: np.ndarray, highs: np.ndarray, size: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) float32 origins and int64 cell counts of the grids spanning lows..highs."""
    if not (np.isfinite(lows).all() and np.isfinite(highs).all()):
        # The kernels index their grids without bounds checks: a NaN or infinite point has no cell.
        raise ValueError("a cloud has a NaN or infinite coordinate; clouds must be finite points")
    origin = np.ascontiguousarray(lows, np.float32)
    # The same float32 arithmetic as the points' indices, so no point's index reaches `shape`.
    shape = ((highs.astype(np.float32) - origin) / size).astype(np.int64) + 1
    if shape.max(initial=0) > AXIS_CELLS_LIMIT:
        raise ValueError(
            f"clouds span more than {AXIS_CELLS_LIMIT} voxels on an axis; is the voxel size right?"
        )
    return origin, shape


def _kernel_clouds(clouds: CloudSet) -> tuple[np.ndarray, np.ndarray]:
    """The (3, P) float32 coordinate rows and int64 offsets the kernels read, in the dtypes they were
    compiled for (one compiled version)."""
    return np.ascontiguousarray(clouds.columns, np.float32), clouds.offsets.astype(np.int64, copy=False)
