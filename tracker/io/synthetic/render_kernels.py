"""Compiled ray-ellipsoid hits of one body part over its pixel window.

A figure is a handful of ellipsoids, each cast over its own projected box; in numpy every pixel went
through some fifteen whole-window passes (the quadratic's coefficients, the discriminant, the root,
the test): at a crowd's fifty figures, about half of a geometry-only render (ground truth's) and a
sixth of a full one. Here each pixel
is visited once, in the arithmetic numpy used, operation for operation and in its order, so the
depths are the same to the bit (tests compare with the numpy expression).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def ellipsoid_hits(
    coefficients: np.ndarray,
    row0: int,
    row1: int,
    col0: int,
    col1: int,
    camera: tuple[float, float, float, float],
    near: float,
) -> np.ndarray:
    """Depth (row1 - row0, col1 - col0) of each pixel's first hit, inf where its ray misses or hits
    nearer than `near`. coefficients (10,) float64 are the ellipsoid's, in the order of
    render.cast_ellipsoid: n0.n0, n1.n1, 2 n0.n1, 2 n0.n2, 2 n1.n2, n2.n2, n0.f, n1.f, n2.f, f.f - 1;
    camera is (fx, fy, cx, cy)."""
    fx, fy, cx, cy = camera
    s00, s11, s01x2, s02x2, s12x2, s22 = coefficients[:6]
    n0f, n1f, n2f, ff1 = coefficients[6:]
    depth = np.empty((row1 - row0, col1 - col0), np.float64)
    for r in range(row1 - row0):
        dv = (float(row0 + r) + 0.5 - cy) / fy
        for c in range(col1 - col0):
            du = (float(col0 + c) + 0.5 - cx) / fx
            a = s00 * du * du + s11 * dv * dv + s01x2 * du * dv + s02x2 * du + s12x2 * dv + s22
            b = n0f * du + n1f * dv + n2f
            discriminant = b * b - a * ff1
            hit = np.inf
            if discriminant >= 0.0:
                t = (b - math.sqrt(discriminant)) / a
                if t > near:
                    hit = t
            depth[r, c] = hit
    return depth
