"""Voxelisation of point clouds and the voxel 3D IoU matrix.

IoU = |A and B| / |A or B| over the sets of occupied voxels. The paper's grid is anchored per pair at
the min corner of both clouds (`grid="pair"`); `grid="global"` voxelises every cloud once on the grid
anchored at the origin (faster, slightly different at voxel borders). Pairs whose bounds, grown by one
voxel, do not overlap cannot share a voxel and are 0 without being voxelised.

All candidate pairs are evaluated at once, without Python loops over points. On the pair grid every
pair gets its own block of a flat cell array; each point writes its index into its cell (the last
writer wins), so exactly one point per occupied cell reads its own index back: that picks one
representative per voxel in O(points), with no sort and no pass over empty cells (the cell array is
allocated zeroed by the OS and only touched where points land). A pair whose grid is astronomically
large (far outliers) falls back to packed integer keys and a sort. Both give the same counts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import scipy.sparse as sp

from tracker.clouds import CloudSet, point_indices

MAX_CELLS_PER_CHUNK = 1 << 25
"""Cells addressed at once (int32 each, allocated lazily); a pair with more cells takes the sort path."""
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
    """(N,) voxels each cloud occupies on the global grid (0 for an empty cloud), all clouds at once."""
    cloud_set = as_cloud_set(clouds)
    if not len(cloud_set):
        return np.zeros(0, np.int64)
    owner, _ = _cloud_voxels(cloud_set, voxel_size)
    return np.bincount(owner, minlength=len(cloud_set))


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
    out = np.empty(ia.size)
    huge = np.flatnonzero(cells > MAX_CELLS_PER_CHUNK)
    if huge.size:
        out[huge] = _sorted_pairs(a, b, ia[huge], ib[huge], origin[huge], size)
    chosen = np.flatnonzero(cells <= MAX_CELLS_PER_CHUNK)
    start = 0
    while start < chosen.size:
        # Take pairs until their cells reach the budget (at least one pair).
        budget = np.cumsum(cells[chosen[start:]])
        stop = start + max(1, int(np.searchsorted(budget, MAX_CELLS_PER_CHUNK, side="right")))
        part = chosen[start:stop]
        out[part] = _scattered_pairs(a, b, ia[part], ib[part], origin[part], shape[part], cells[part], size)
        start = stop
    return out


def _pair_voxels(
    clouds: CloudSet, which: np.ndarray, origin: np.ndarray, voxel_size: np.float32
) -> tuple[np.ndarray, np.ndarray]:
    """Voxel coordinates (int32) of the points of clouds[which[k]] on pair k's grid, and k for each point."""
    sizes = clouds.sizes[which]
    pair = np.repeat(np.arange(which.size, dtype=np.int32), sizes)
    relative = clouds.points[point_indices(clouds.offsets[which], sizes)] - origin[pair]
    relative /= voxel_size
    return relative.astype(np.int32), pair


def _representatives(flat: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Indices of one point per distinct cell: each point writes its number, the last writer wins."""
    number = np.arange(1, flat.size + 1, dtype=np.int32)
    grid[flat] = number
    return np.flatnonzero(grid[flat] == number)


def _scattered_pairs(
    a: CloudSet,
    b: CloudSet,
    ia: np.ndarray,
    ib: np.ndarray,
    origin: np.ndarray,
    shape: np.ndarray,
    cells: np.ndarray,
    voxel_size: np.float32,
) -> np.ndarray:
    count = ia.size
    # Cell numbers of a chunk stay below MAX_CELLS_PER_CHUNK (2**25): int32 throughout.
    offsets = np.concatenate([[0], np.cumsum(cells)[:-1]]).astype(np.int32)
    stride_y = shape[:, 0].astype(np.int32)
    stride_z = (shape[:, 0] * shape[:, 1]).astype(np.int32)

    def cell_indices(clouds: CloudSet, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ijk, pair = _pair_voxels(clouds, which, origin, voxel_size)
        return offsets[pair] + ijk[:, 0] + stride_y[pair] * ijk[:, 1] + stride_z[pair] * ijk[:, 2], pair

    total = int(cells.sum())
    flat_a, pair_a = cell_indices(a, ia)
    flat_b, pair_b = cell_indices(b, ib)
    grid_a = np.zeros(total, np.int32)
    grid_b = np.zeros(total, np.int32)
    reps_a = _representatives(flat_a, grid_a)
    reps_b = _representatives(flat_b, grid_b)
    count_a = np.bincount(pair_a[reps_a], minlength=count)
    count_b = np.bincount(pair_b[reps_b], minlength=count)
    shared = grid_b[flat_a[reps_a]] != 0
    inter = np.bincount(pair_a[reps_a][shared], minlength=count)
    return inter / (count_a + count_b - inter)


def _sorted_pairs(
    a: CloudSet, b: CloudSet, ia: np.ndarray, ib: np.ndarray, origin: np.ndarray, voxel_size: np.float32
) -> np.ndarray:
    """Packed (pair, voxel) keys and a sort, for pairs whose grids are too large to address."""
    count = ia.size
    ijk_a, pair_a = _pair_voxels(a, ia, origin, voxel_size)
    ijk_b, pair_b = _pair_voxels(b, ib, origin, voxel_size)
    keys_a = np.unique(_pack(ijk_a.astype(np.int64), pair_a))
    keys_b = np.unique(_pack(ijk_b.astype(np.int64), pair_b))
    shared = np.intersect1d(keys_a, keys_b, assume_unique=True)
    shift = 3 * AXIS_BITS
    count_a = np.bincount(keys_a >> shift, minlength=count)
    count_b = np.bincount(keys_b >> shift, minlength=count)
    inter = np.bincount(shared >> shift, minlength=count)
    return inter / (count_a + count_b - inter)
