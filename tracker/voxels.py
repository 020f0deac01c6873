"""Voxelisation of point clouds and the voxel 3D IoU matrix.

IoU = |A and B| / |A or B| over the sets of occupied voxels. The paper's grid is anchored per pair at
the min corner of both clouds (`grid="pair"`); `grid="global"` voxelises every cloud once on the grid
anchored at the origin (faster, slightly different at voxel borders). Pairs whose bounds, grown by one
voxel, do not overlap cannot share a voxel and are 0 without being voxelised.

The per-pair grid is evaluated for all candidate pairs at once: every pair gets a small dense
occupancy grid spanning both clouds, points are scattered into it, and counts come from reductions,
so there is no sort and no Python loop over points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import scipy.sparse as sp

MAX_CELLS_PER_CHUNK = 1 << 23
"""Occupancy cells scattered at once; bounds the memory of one chunk of pairs (~8 MiB per grid)."""


def voxel_indices(cloud: np.ndarray, voxel_size: float) -> np.ndarray:
    """Unique occupied voxels (m, 3) int32 of a cloud on the global grid (centre (ijk + 0.5) * size)."""
    if cloud.shape[0] == 0:
        return np.empty((0, 3), np.int32)
    ijk = np.floor(cloud.astype(np.float64) / voxel_size).astype(np.int64)
    return np.unique(ijk, axis=0).astype(np.int32)


def _bounds(clouds: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    count = len(clouds)
    lows = np.full((count, 3), np.inf)
    highs = np.full((count, 3), -np.inf)
    sizes = np.array([c.shape[0] for c in clouds], dtype=np.int64)
    for i, cloud in enumerate(clouds):
        if cloud.shape[0]:
            lows[i] = cloud.min(axis=0)
            highs[i] = cloud.max(axis=0)
    return lows, highs, sizes


def candidate_pairs(
    clouds_a: Sequence[np.ndarray], clouds_b: Sequence[np.ndarray], voxel_size: float
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (ia, ib) of non-empty clouds whose bounds, grown by one voxel, overlap."""
    lows_a, highs_a, sizes_a = _bounds(clouds_a)
    lows_b, highs_b, sizes_b = _bounds(clouds_b)
    overlap = (
        (lows_a[:, None, :] <= highs_b[None, :, :] + voxel_size)
        & (lows_b[None, :, :] <= highs_a[:, None, :] + voxel_size)
    ).all(axis=2)
    overlap &= (sizes_a[:, None] > 0) & (sizes_b[None, :] > 0)
    return np.nonzero(overlap)


def voxel_iou_matrix(
    clouds_a: Sequence[np.ndarray],
    clouds_b: Sequence[np.ndarray],
    voxel_size: float,
    grid: Literal["pair", "global"] = "pair",
) -> np.ndarray:
    """(A, B) voxel IoU between two lists of (n, 3) clouds; an empty cloud has IoU 0 with everything."""
    result = np.zeros((len(clouds_a), len(clouds_b)))
    if not len(clouds_a) or not len(clouds_b):
        return result
    ia, ib = candidate_pairs(clouds_a, clouds_b, voxel_size)
    if ia.size == 0:
        return result
    if grid == "global":
        result[ia, ib] = _global_grid_iou(clouds_a, clouds_b, ia, ib, voxel_size)
    else:
        result[ia, ib] = _pair_grid_iou(clouds_a, clouds_b, ia, ib, voxel_size)
    return result


def _global_grid_iou(
    clouds_a: Sequence[np.ndarray],
    clouds_b: Sequence[np.ndarray],
    ia: np.ndarray,
    ib: np.ndarray,
    voxel_size: float,
) -> np.ndarray:
    """IoU on the global grid for the candidate pairs, via an (object x voxel) incidence product."""
    voxels_a = [voxel_indices(c, voxel_size).astype(np.int64) for c in clouds_a]
    voxels_b = [voxel_indices(c, voxel_size).astype(np.int64) for c in clouds_b]
    every = np.concatenate(voxels_a + voxels_b)
    _, column = np.unique(every, axis=0, return_inverse=True)
    column = column.ravel()
    counts_a = np.array([v.shape[0] for v in voxels_a])
    counts_b = np.array([v.shape[0] for v in voxels_b])
    split = counts_a.sum()
    n_cols = int(column.max()) + 1
    incidence_a = sp.csr_matrix(
        (np.ones(split), (np.repeat(np.arange(len(voxels_a)), counts_a), column[:split])),
        shape=(len(voxels_a), n_cols),
    )
    incidence_b = sp.csr_matrix(
        (np.ones(column.size - split), (np.repeat(np.arange(len(voxels_b)), counts_b), column[split:])),
        shape=(len(voxels_b), n_cols),
    )
    inter = np.asarray((incidence_a @ incidence_b.T)[ia, ib]).ravel()
    union = counts_a[ia] + counts_b[ib] - inter
    return inter / union


def _gather(clouds: Sequence[np.ndarray], which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of clouds[which[0]], clouds[which[1]], ... concatenated, and the pair index of each point."""
    sizes = np.array([clouds[i].shape[0] for i in which], dtype=np.int64)
    points = np.concatenate([clouds[i] for i in which]).astype(np.float64)
    owner = np.repeat(np.arange(which.size), sizes)
    return points, owner


def _pair_grid_iou(
    clouds_a: Sequence[np.ndarray],
    clouds_b: Sequence[np.ndarray],
    ia: np.ndarray,
    ib: np.ndarray,
    voxel_size: float,
) -> np.ndarray:
    """IoU on per-pair grids anchored at each pair's min corner, in chunks of bounded memory."""
    lows_a, highs_a, _ = _bounds(clouds_a)
    lows_b, highs_b, _ = _bounds(clouds_b)
    origin = np.minimum(lows_a[ia], lows_b[ib])
    top = np.maximum(highs_a[ia], highs_b[ib])
    shape = np.floor((top - origin) / voxel_size).astype(np.int64) + 1
    cells = shape.prod(axis=1)
    out = np.empty(ia.size)
    start = 0
    while start < ia.size:
        # Take pairs until the chunk's occupancy grids reach the cell budget (at least one pair).
        budget = np.cumsum(cells[start:])
        stop = start + max(1, int(np.searchsorted(budget, MAX_CELLS_PER_CHUNK, side="right")))
        chunk = slice(start, stop)
        out[chunk] = _pair_chunk(
            clouds_a, clouds_b, ia[chunk], ib[chunk], origin[chunk], shape[chunk], cells[chunk], voxel_size
        )
        start = stop
    return out


def _pair_chunk(
    clouds_a: Sequence[np.ndarray],
    clouds_b: Sequence[np.ndarray],
    ia: np.ndarray,
    ib: np.ndarray,
    origin: np.ndarray,
    shape: np.ndarray,
    cells: np.ndarray,
    voxel_size: float,
) -> np.ndarray:
    offsets = np.concatenate([[0], np.cumsum(cells)])
    total = int(offsets[-1])

    def occupancy(clouds: Sequence[np.ndarray], which: np.ndarray) -> np.ndarray:
        points, pair = _gather(clouds, which)
        ijk = np.floor((points - origin[pair]) / voxel_size).astype(np.int64)
        # Points at the pair's far corner can round to shape; clip keeps them in the last voxel.
        ijk = np.minimum(ijk, shape[pair] - 1)
        flat = offsets[pair] + ijk[:, 0] + shape[pair, 0] * (ijk[:, 1] + shape[pair, 1] * ijk[:, 2])
        grid = np.zeros(total, bool)
        grid[flat] = True
        return grid

    grid_a = occupancy(clouds_a, ia)
    grid_b = occupancy(clouds_b, ib)
    starts = offsets[:-1]
    count_a = np.add.reduceat(grid_a, starts, dtype=np.int64)
    count_b = np.add.reduceat(grid_b, starts, dtype=np.int64)
    inter = np.add.reduceat(grid_a & grid_b, starts, dtype=np.int64)
    return inter / (count_a + count_b - inter)
