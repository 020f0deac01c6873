"""Compiled loop that counts the lattice pixels two objects share, pair by pair (mask IoU's numerator).

Masks are kept as windows of bits on the frame lattice (tracker.masks.lattice_windows); a pair shares
only pixels inside both windows, so each candidate pair walks the overlap of its two windows once.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def shared_pixels(
    bits_a: np.ndarray,
    windows_a: np.ndarray,
    bits_b: np.ndarray,
    windows_b: np.ndarray,
    stride: int,
    ia: np.ndarray,
    ib: np.ndarray,
) -> np.ndarray:
    """(n,) int64: for pair k, the lattice pixels set in both object ia[k] of a and object ib[k] of b.

    windows[i] = (row0, col0, rows, cols, first bit or -1 for a whole box): object i covers the pixels
    (row0 + r * stride, col0 + c * stride), r < rows, c < cols, whose bit bits[first + r * cols + c] is
    set (all of them for a whole box). Every window starts on the lattice, so the overlap of two windows
    is on it too."""
    shared = np.zeros(ia.size, np.int64)
    for k in range(ia.size):
        row0_a, col0_a, rows_a, cols_a, first_a = windows_a[ia[k]]
        row0_b, col0_b, rows_b, cols_b, first_b = windows_b[ib[k]]
        top = max(row0_a, row0_b)
        bottom = min(row0_a + rows_a * stride, row0_b + rows_b * stride)
        left = max(col0_a, col0_b)
        right = min(col0_a + cols_a * stride, col0_b + cols_b * stride)
        count = 0
        for row in range(top, bottom, stride):
            line_a = first_a + ((row - row0_a) // stride) * cols_a
            line_b = first_b + ((row - row0_b) // stride) * cols_b
            for col in range(left, right, stride):
                if first_a >= 0 and not bits_a[line_a + (col - col0_a) // stride]:
                    continue
                if first_b >= 0 and not bits_b[line_b + (col - col0_b) // stride]:
                    continue
                count += 1
        shared[k] = count
    return shared
