"""A stage's cue matrices as pictures to read at a glance in the viewer's 2D views: no Rerun, only what to
draw (the writer logs it).

Each cue is a picture of (R + 1) x (C + 1) cells: the first row holds the track ids (`t7`), the first
column the detection rows (`d3`), and cell (i + 1, j + 1) the pair's value, coloured on a fixed scale per
cue (cue_range: 0-1 for the IoUs, symmetric about 0 for direction and the cosine, the total from its
lowest to its highest sum), so that a colour means the same value on every frame and in both runs of a
diff. The values are written in the
cells of matrices up to LABELLED_CELLS pairs (larger ones: the numbers tab and the tensor). The stage's
decisions are marked on every cue's picture: matched pairs framed in green, pairs the solver chose but
the gate rejected in red, and the value of a pair below the gate ends in `·`, as in the numbers tab.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from tracker.trace import StageTrace

LABELLED_CELLS = 900
"""Matrices with at most this many pairs (30 x 30) have their values written in the picture."""
HEADER_COLOUR = (38, 38, 38)
DIVERGING = frozenset({"direction", "appearance"})
"""Cues that take both signs about a meaningful 0: drawn on a diverging scale (blue below 0, red above,
0 in white); the others on viridis."""
BELOW_GATE = "·"


def cue_range(cue: str, config: Mapping[str, Any]) -> tuple[float, float]:
    """The values a cue can take under a TrackerConfig (as a dict): its picture's fixed colour scale.

    2D, mask and voxel IoU in [0, 1]; direction consistency in +-inertia / 2 (OC-SORT's (pi/2 - angle) / pi
    times inertia and the detection score); appearance, a cosine, in [-1, 1]; its adaptive weight in
    [w, w + aw_param]; total, the geometric cue + direction + weight * cosine, from -inertia / 2 (no
    overlap, the worst direction, no likeness) to the highest sum. A negative cosine (rare between
    person embeddings) takes a total below that: its cell has the scale's lowest colour, its number
    the value.
    """
    half_turn = 0.5 * float(config.get("inertia", 0.2))
    weight = float(config.get("appearance_weight", 2.2))
    bonus = float(config.get("appearance_aw_param", 1.7))
    ranges = {
        "iou2d": (0.0, 1.0),
        "mask_iou": (0.0, 1.0),
        "voxel_iou": (0.0, 1.0),
        "direction": (-half_turn, half_turn),
        "appearance": (-1.0, 1.0),
        "appearance_weight": (weight, weight + bonus),
    }
    appearance = weight + bonus if config.get("appearance") else 0.0
    ranges["total"] = (-half_turn, 1.0 + half_turn + appearance)
    lo, hi = ranges.get(cue, (0.0, 1.0))
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


@cache
def _scale(diverging: bool) -> np.ndarray:
    """(256, 3) uint8 colours: viridis, or coolwarm for signed cues (matplotlib's, imported once)."""
    from matplotlib import colormaps

    colours = colormaps["coolwarm" if diverging else "viridis"](np.linspace(0.0, 1.0, 256))[:, :3]
    return np.round(colours * 255).astype(np.uint8)


def heat(values: np.ndarray, cue: str, value_range: tuple[float, float]) -> np.ndarray:
    """The cue's picture: (R + 1, C + 1, 3) uint8, the header row and column dark, the values coloured."""
    lo, hi = value_range
    rows, cols = values.shape
    image = np.empty((rows + 1, cols + 1, 3), np.uint8)
    image[...] = HEADER_COLOUR
    scaled = np.nan_to_num((values - lo) / (hi - lo), nan=0.0)
    steps = np.clip(np.round(scaled * 255), 0, 255).astype(np.intp)
    image[1:, 1:] = _scale(cue in DIVERGING)[steps]
    return image


def cell_centres(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N, 2) x, y of the centres of the pairs' cells (row i, column j -> cell (i + 1, j + 1))."""
    return np.stack([cols + 1.5, rows + 1.5], axis=1).astype(np.float32)


@dataclass(frozen=True)
class StagePicture:
    """What every cue picture of a stage shares: the axes' labels and the decisions' frames."""

    axis_positions: np.ndarray
    """(C + R, 2) float32: the header cells' centres, columns first."""
    axis_labels: np.ndarray
    """(C + R,) str objects: `t<id>` then `d<row>`."""
    matched: np.ndarray
    """(K, 2) float32 centres of the matched pairs' cells."""
    rejected: np.ndarray
    """(G, 2) float32 centres of the pairs the solver chose and the gate rejected."""
    below_gate: np.ndarray
    """(R, C) bool: pairs whose geometric cue is under the gate."""


def _cells_of(pairs: np.ndarray, stage: StageTrace) -> np.ndarray:
    rows = {int(d): i for i, d in enumerate(stage.det_rows)}
    cols = {int(t): j for j, t in enumerate(stage.track_ids)}
    kept = [(rows[d], cols[t]) for d, t in pairs.tolist() if d in rows and t in cols]
    found = np.array(kept, np.int64).reshape(-1, 2)
    return cell_centres(found[:, 0], found[:, 1])


def stage_picture(stage: StageTrace) -> StagePicture:
    cols, rows = np.arange(stage.track_ids.size), np.arange(stage.det_rows.size)
    positions = np.concatenate(
        [
            np.stack([cols + 1.5, np.full(cols.size, 0.5)], axis=1),
            np.stack([np.full(rows.size, 0.5), rows + 1.5], axis=1),
        ]
    ).astype(np.float32)
    labels = [f"t{int(t)}" for t in stage.track_ids] + [f"d{int(d)}" for d in stage.det_rows]
    return StagePicture(
        axis_positions=positions,
        axis_labels=np.array(labels, dtype=object),
        matched=_cells_of(stage.matches, stage),
        rejected=_cells_of(stage.rejected, stage),
        below_gate=~stage.gate.astype(bool),
    )


def value_labels(values: np.ndarray, below_gate: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Every cell's centre and its value as text (2 decimals, `·` below the gate), or None for a matrix
    larger than LABELLED_CELLS pairs."""
    if values.size == 0 or values.size > LABELLED_CELLS:
        return None
    rows, cols = np.indices(values.shape)
    texts = np.char.mod("%.2f", values.ravel()).astype(object)
    texts[below_gate.ravel()] += BELOW_GATE
    return cell_centres(rows.ravel(), cols.ravel()), texts
