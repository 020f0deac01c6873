"""Compiled loops for voxel counts on per-pair grids: each pair's clouds marked on a grid of its own.

On a pair grid (anchored at the pair's min corner) a point's voxel depends on the pair, so every
candidate pair voxelises both of its clouds and the cost is one visit per point per pair. numpy spends
about fifteen whole-array passes on that (indices per axis, flat cell numbers, occupancy, sums);
compiled, a pair takes three: one branch-free loop that LLVM turns into SIMD divisions gives each
point its cell, one loop of stores marks the cells, and one pass reads the counts back.

Two ways to read the counts back, both exact:
- swept: a grid with few cells per point (a person's cloud at 0.2-0.4 m has about 80 cells for
  thousands of points) is summed cell by cell and cleared in the same pass;
- by points: a grid with many more cells than points (a mask that strays onto the background far
  behind the person) is read and cleared at the points' own cells, so only they are touched.
A grid too large to allocate (more than max_grid_cells) is left to the caller (tracker.voxels sorts its
cells with numpy): compiling a sort here took about 3 s of a fresh checkout's first run.

The scratch grids and cell buffers are allocated once per call for the largest pair. Voxel indices are
computed as numpy would, (p - origin) / size in float32 truncated to an integer, so the counts are
those of the definition to the bit (tests compare with Python sets of voxel tuples).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def pair_grid_counts(
    columns_a: np.ndarray,
    offsets_a: np.ndarray,
    columns_b: np.ndarray,
    offsets_b: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    origin: np.ndarray,
    shape: np.ndarray,
    voxel_size: np.float32,
    swept_cells_per_point: int,
    max_grid_cells: int,
) -> np.ndarray:
    """(3, n) occupied voxels of cloud a[ia[k]], of cloud b[ib[k]] and of both, on grid k (origin[k],
    shape[k]); -1 for a pair whose grid has more than max_grid_cells cells. Clouds are (3, P) float32
    coordinate rows with int64 offsets."""
    count = ia.size
    grid_cells, most_points = 0, 0
    for pair in range(count):
        cells = shape[pair, 0] * shape[pair, 1] * shape[pair, 2]
        if cells <= max_grid_cells:
            grid_cells = max(grid_cells, cells)
        points_a = offsets_a[ia[pair] + 1] - offsets_a[ia[pair]]
        points_b = offsets_b[ib[pair] + 1] - offsets_b[ib[pair]]
        most_points = max(most_points, points_a, points_b)
    scratch = _scratch(grid_cells, most_points)
    counts = np.zeros((3, count), np.int64)
    for pair in range(count):
        a_range = (offsets_a[ia[pair]], offsets_a[ia[pair] + 1])
        b_range = (offsets_b[ib[pair]], offsets_b[ib[pair] + 1])
        counts[0, pair], counts[1, pair], counts[2, pair] = _count_pair(
            scratch,
            columns_a,
            a_range,
            columns_b,
            b_range,
            origin[pair],
            shape[pair],
            voxel_size,
            swept_cells_per_point,
            max_grid_cells,
        )
    return counts


@numba.njit(cache=True, nogil=True)
def _scratch(grid_cells: int, points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zeroed occupancy grids for both clouds (left zeroed after every pair) and their cell buffers,
    sized for the largest pair of a call."""
    return (
        np.zeros(grid_cells, np.uint8),
        np.zeros(grid_cells, np.uint8),
        np.empty(points, np.int32),
        np.empty(points, np.int32),
    )


@numba.njit(cache=True, nogil=True)
def _count_pair(
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    columns_a: np.ndarray,
    a_range: tuple[int, int],
    columns_b: np.ndarray,
    b_range: tuple[int, int],
    origin: np.ndarray,
    shape: np.ndarray,
    voxel_size: np.float32,
    swept_cells_per_point: int,
    max_grid_cells: int,
) -> tuple[int, int, int]:
    """Occupied voxels of points a_range of columns_a, of b_range of columns_b, and of both."""
    cells = shape[0] * shape[1] * shape[2]
    if cells > max_grid_cells:
        return -1, -1, -1
    grid_a, grid_b, buffer_a, buffer_b = scratch
    points_a, points_b = a_range[1] - a_range[0], b_range[1] - b_range[0]
    cells_a, cells_b = buffer_a[:points_a], buffer_b[:points_b]
    _cells_into(cells_a, columns_a, a_range[0], origin, shape, voxel_size)
    _cells_into(cells_b, columns_b, b_range[0], origin, shape, voxel_size)
    # Stores only: reading a cell before writing it would chain each point to the one before.
    for cell in cells_a:
        grid_a[cell] = 1
    for cell in cells_b:
        grid_b[cell] = 1
    count_a, count_b, both = 0, 0, 0
    if cells <= swept_cells_per_point * (points_a + points_b):
        for cell in range(cells):
            count_a += grid_a[cell]
            count_b += grid_b[cell]
            both += grid_a[cell] & grid_b[cell]
            grid_a[cell] = 0
            grid_b[cell] = 0
    else:
        # Each cell is counted at the first of its points and cleared, so later ones read 0.
        for cell in cells_a:
            count_a += grid_a[cell]
            both += grid_a[cell] & grid_b[cell]
            grid_a[cell] = 0
        for cell in cells_b:
            count_b += grid_b[cell]
            grid_b[cell] = 0
    return count_a, count_b, both


@numba.njit(cache=True, nogil=True)
def _cells_into(
    out: np.ndarray, columns: np.ndarray, start: int, origin: np.ndarray, shape: np.ndarray, size: np.float32
) -> None:
    """out[p] = flat cell of point start + p on the grid (origin, shape); int32, since a swept grid has
    at most max_grid_cells (< 2**31) cells. No branches, so the divisions run as SIMD."""
    # The cloud's own slices, indexed from 0, and the origin as scalars: with `start + p` as the index
    # and origin[i] read in the loop, LLVM kept the loop's divisions but not its pace (15 % slower).
    stop = start + out.size
    xs, ys, zs = columns[0, start:stop], columns[1, start:stop], columns[2, start:stop]
    origin_x, origin_y, origin_z = origin[0], origin[1], origin[2]
    stride_y, stride_z = np.int32(shape[0]), np.int32(shape[0] * shape[1])
    for p in range(out.size):
        # (p - origin) >= 0 since the origin is the pair's min corner, so truncation is the floor.
        out[p] = (
            np.int32((xs[p] - origin_x) / size)
            + stride_y * np.int32((ys[p] - origin_y) / size)
            + stride_z * np.int32((zs[p] - origin_z) / size)
        )
