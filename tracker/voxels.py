"""Voxelisation of point clouds and the voxel 3D IoU matrix.

IoU = |A and B| / |A or B| over the sets of occupied voxels. The paper's grid is anchored per pair at
the min corner of both clouds (`grid="pair"`); `grid="global"` voxelises every cloud once on the grid
anchored at the origin (faster, slightly different at voxel borders). Pairs whose bounds, grown by one
voxel, do not overlap cannot share a voxel and are 0 without being voxelised.

On the pair grid a point's voxel depends on the pair's origin, so each candidate pair voxelises both
of its clouds; that work is what is kept small. All pairs of a chunk are evaluated at once, without
Python loops over points or pairs: every pair owns a block of a flat occupancy array (one byte per cell
of its grid, which for person-sized clouds has far fewer cells than points), each point marks its cell,
and the counts and the intersection are sums over the blocks. Coordinates are read per axis from the
clouds' (3, P) columns, and chunks of about 2**17 points keep the arrays in the CPU's cache. A pair whose
grid has many more cells than points (a mask that strays onto the background far behind the person)
is not swept: each point writes its number into its cell and the one that reads it back represents the
cell, O(points), touching only the memory pages points land in. A grid too large to address at all
takes packed integer keys and a sort. All three give exactly the counts of the definition (tests
compare each with Python sets of voxels).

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
import scipy.sparse as sp

from tracker.clouds import CloudSet, point_indices

MAX_CELLS_PER_CHUNK = 1 << 25
"""The most cells one pair's grid may have (one byte each); a pair with more takes the sort path."""
POINTS_PER_CHUNK = 1 << 17
"""Points (of both clouds of all pairs) handled at once: small enough that a chunk's arrays stay in the
CPU's cache, large enough that the per-call cost of numpy vanishes (about 3x faster than one chunk)."""
CELLS_PER_POINT = 8
"""A pair whose grid has more cells than this per point takes the sort path: sweeping its cells would
cost more than sorting its points."""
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
    grids are (0 for an empty cloud); all clouds at once, by the pair grid's occupancy sweep."""
    cloud_set = as_cloud_set(clouds)
    counts = np.zeros(len(cloud_set), np.int64)
    which = np.flatnonzero(cloud_set.sizes > 0)
    if not which.size:
        return counts
    size = np.float32(voxel_size)
    origin = cloud_set.lows[which].astype(np.float32)
    shape = ((cloud_set.highs[which].astype(np.float32) - origin) / size).astype(np.int64) + 1
    cells, points = shape.prod(axis=1), cloud_set.sizes[which]
    swept = np.flatnonzero((cells <= MAX_CELLS_PER_CHUNK) & (cells <= CELLS_PER_POINT * points))
    for part in _chunks(points[swept], POINTS_PER_CHUNK, cells[swept], MAX_CELLS_PER_CHUNK):
        chosen = swept[part]
        grid, starts = _occupied_blocks(cloud_set, which[chosen], origin[chosen], shape[chosen], size)
        counts[which[chosen]] = np.add.reduceat(grid, starts, dtype=np.int64)
    # A grid far larger than its points (a stray point far behind the person): sort its points instead.
    sorted_clouds = np.setdiff1d(np.arange(which.size), swept)
    if sorted_clouds.size:
        indices, sizes = _pair_axis_indices(cloud_set, which[sorted_clouds], origin[sorted_clouds], size)
        owner = np.repeat(np.arange(sorted_clouds.size), sizes)
        unique = np.unique(_pack(indices.T.astype(np.int64), owner)) >> (3 * AXIS_BITS)
        counts[which[sorted_clouds]] = np.bincount(unique, minlength=sorted_clouds.size)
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
    origin = np.minimum(a.lows[ia], b.lows[ib]).astype(np.float32)
    top = np.maximum(a.highs[ia], b.highs[ib]).astype(np.float32)
    # The same float32 arithmetic as the points' indices, so no point's index reaches `shape`.
    shape = ((top - origin) / size).astype(np.int64) + 1
    cells = shape.prod(axis=1)
    points = a.sizes[ia] + b.sizes[ib]
    out = np.empty(ia.size)
    huge = cells > MAX_CELLS_PER_CHUNK
    # A grid much larger than its points (outliers far from the person) is not swept: its points
    # find their cells' representatives instead, touching only the cells they land in.
    sparse = ~huge & (cells > CELLS_PER_POINT * points)
    for method, which in ((_occupancy_pairs, ~huge & ~sparse), (_representative_pairs, sparse)):
        chosen = np.flatnonzero(which)
        for part in _chunks(points[chosen], POINTS_PER_CHUNK, cells[chosen], MAX_CELLS_PER_CHUNK):
            pairs = chosen[part]
            out[pairs] = method(a, b, ia[pairs], ib[pairs], origin[pairs], shape[pairs], size)
    sorted_pairs = np.flatnonzero(huge)
    if sorted_pairs.size:
        out[sorted_pairs] = _sorted_pairs(
            a, b, ia[sorted_pairs], ib[sorted_pairs], origin[sorted_pairs], size
        )
    return out


def _chunks(points: np.ndarray, point_budget: int, cells: np.ndarray, cell_budget: int) -> list[slice]:
    """Consecutive slices whose points and cells add up to at most the budgets (at least one item each)."""
    slices, start = [], 0
    while start < points.size:
        fit = min(
            np.searchsorted(np.cumsum(points[start:]), point_budget, side="right"),
            np.searchsorted(np.cumsum(cells[start:]), cell_budget, side="right"),
        )
        stop = start + max(1, int(fit))
        slices.append(slice(start, stop))
        start = stop
    return slices


def _pair_axis_indices(
    clouds: CloudSet, which: np.ndarray, origin: np.ndarray, voxel_size: np.float32
) -> tuple[np.ndarray, np.ndarray]:
    """(3, n) int32 voxel indices of the points of clouds[which[k]] on pair k's grid, pair by pair,
    and each pair's point count, computed on the clouds' coordinate columns."""
    sizes = clouds.sizes[which]
    relative = clouds.columns.take(point_indices(clouds.offsets[which], sizes), axis=1)
    relative -= np.repeat(origin.T, sizes, axis=1)
    relative /= voxel_size
    return relative.astype(np.int32), sizes


def _occupancy_pairs(
    a: CloudSet,
    b: CloudSet,
    ia: np.ndarray,
    ib: np.ndarray,
    origin: np.ndarray,
    shape: np.ndarray,
    voxel_size: np.float32,
) -> np.ndarray:
    """Each pair's grid as a block of a flat occupancy array per side; counts are sums over blocks."""
    grid_a, starts = _occupied_blocks(a, ia, origin, shape, voxel_size)
    grid_b, _ = _occupied_blocks(b, ib, origin, shape, voxel_size)
    count_a = np.add.reduceat(grid_a, starts, dtype=np.int64)
    count_b = np.add.reduceat(grid_b, starts, dtype=np.int64)
    grid_a &= grid_b
    inter = np.add.reduceat(grid_a, starts, dtype=np.int64)
    return inter / (count_a + count_b - inter)


def _occupied_blocks(
    clouds: CloudSet, which: np.ndarray, origin: np.ndarray, shape: np.ndarray, voxel_size: np.float32
) -> tuple[np.ndarray, np.ndarray]:
    """One byte per cell of each grid k (origin[k], shape[k]), laid end to end, set where a point of
    clouds[which[k]] lands; and each grid's first cell."""
    flat, _, starts = _pair_cells(clouds, which, origin, shape, voxel_size)
    grid = np.zeros(int(shape.prod(axis=1).sum()), np.uint8)
    grid[flat] = 1
    return grid, starts


def _pair_cells(
    clouds: CloudSet, which: np.ndarray, origin: np.ndarray, shape: np.ndarray, voxel_size: np.float32
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each point's cell in its pair's block of a flat array of all the pairs' cells (int32), each
    pair's point count, and each block's first cell."""
    cells = shape.prod(axis=1)
    # Cell numbers of a chunk stay below MAX_CELLS_PER_CHUNK (2**25): int32 throughout.
    starts = np.concatenate([[0], np.cumsum(cells)[:-1]]).astype(np.int32)
    strides = np.stack([np.ones_like(cells), shape[:, 0], shape[:, 0] * shape[:, 1]]).astype(np.int32)
    indices, sizes = _pair_axis_indices(clouds, which, origin, voxel_size)
    flat = np.repeat(starts, sizes)
    flat += indices[0]
    for axis in (1, 2):
        indices[axis] *= np.repeat(strides[axis], sizes)
        flat += indices[axis]
    return flat, sizes, starts


def _representative_pairs(
    a: CloudSet,
    b: CloudSet,
    ia: np.ndarray,
    ib: np.ndarray,
    origin: np.ndarray,
    shape: np.ndarray,
    voxel_size: np.float32,
) -> np.ndarray:
    """For mostly empty grids: every point writes its number into its cell (the last writer wins), so one
    point per occupied cell reads its own number back. O(points): the cell array is allocated zeroed by
    the OS and only the pages that points land in are touched."""
    count = ia.size
    total = int(shape.prod(axis=1).sum())
    flat_a, sizes_a, _ = _pair_cells(a, ia, origin, shape, voxel_size)
    flat_b, sizes_b, _ = _pair_cells(b, ib, origin, shape, voxel_size)
    pair_a = np.repeat(np.arange(count), sizes_a)
    pair_b = np.repeat(np.arange(count), sizes_b)
    grid_a, grid_b = np.zeros(total, np.int32), np.zeros(total, np.int32)
    reps_a, reps_b = _representatives(flat_a, grid_a), _representatives(flat_b, grid_b)
    count_a = np.bincount(pair_a[reps_a], minlength=count)
    count_b = np.bincount(pair_b[reps_b], minlength=count)
    shared = grid_b[flat_a[reps_a]] != 0
    inter = np.bincount(pair_a[reps_a][shared], minlength=count)
    return inter / (count_a + count_b - inter)


def _representatives(flat: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Indices of one point per distinct cell: each point writes its number, the last writer wins."""
    number = np.arange(1, flat.size + 1, dtype=np.int32)
    grid[flat] = number
    return np.flatnonzero(grid[flat] == number)


def _sorted_pairs(
    a: CloudSet, b: CloudSet, ia: np.ndarray, ib: np.ndarray, origin: np.ndarray, voxel_size: np.float32
) -> np.ndarray:
    """Packed (pair, voxel) keys and a sort, for pairs whose grids are too large to sweep."""
    count = ia.size

    def keys(clouds: CloudSet, which: np.ndarray) -> np.ndarray:
        indices, sizes = _pair_axis_indices(clouds, which, origin, voxel_size)
        pair = np.repeat(np.arange(count), sizes)
        return np.unique(_pack(indices.T.astype(np.int64), pair))

    keys_a, keys_b = keys(a, ia), keys(b, ib)
    shared = np.intersect1d(keys_a, keys_b, assume_unique=True)
    shift = 3 * AXIS_BITS
    count_a = np.bincount(keys_a >> shift, minlength=count)
    count_b = np.bincount(keys_b >> shift, minlength=count)
    inter = np.bincount(shared >> shift, minlength=count)
    return inter / (count_a + count_b - inter)
