"""CloudStats: how good the point clouds were that voxel association used, per frame or summed over a run.

The tracker measures them on every frame whose decisions used clouds (FrameResult.clouds, FrameTrace.clouds);
a run sums them and warns when voxel IoU cannot grade overlap at this depth and voxel size.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

DEGENERATE_SHARE = 0.8
"""Voxel IoU is degenerate when at least this share of overlapping pairs is exactly 0 or exactly 1..."""
DEGENERATE_VOXELS = 4
"""...or when the median object occupies at most this many voxels: it cannot grade overlap then."""
MIN_PAIRS_TO_JUDGE = 20


@dataclass(frozen=True)
class CloudStats:
    """How good the clouds were that the association used, on one frame or summed over a run: the
    depth-quality diagnostic of voxel runs.

    Pairs are stage-1 (detection, track) pairs whose boxes overlap (2D IoU > 0) and whose clouds are
    both non-empty: there voxel IoU should grade the overlap, and exactly 0 or exactly 1 says it cannot
    (depth puts them apart, or the voxels are too coarse to tell them apart).
    """

    detections: int
    empty_detections: int
    tracks: int
    """Track clouds of stages 1-2 (built only on frames with detections)."""
    empty_tracks: int
    pixels: int = 0
    """Lattice pixels under the detections' masks (or boxes)."""
    valid_pixels: int = 0
    """Of them, those with valid depth."""
    pairs: int = 0
    pairs_zero: int = 0
    pairs_one: int = 0
    occupied_voxels: tuple[int, ...] = ()
    """Voxels each detection's non-empty cloud occupies (on the global grid of the run's voxel size)."""

    def __add__(self, other: CloudStats) -> CloudStats:
        return CloudStats(*(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)))

    @property
    def depth_validity(self) -> float:
        return self.valid_pixels / self.pixels if self.pixels else math.nan

    @property
    def median_occupied_voxels(self) -> float:
        return float(np.median(self.occupied_voxels)) if self.occupied_voxels else math.nan

    @property
    def degenerate_share(self) -> float:
        """Share of overlapping pairs whose voxel IoU is exactly 0 or exactly 1."""
        return (self.pairs_zero + self.pairs_one) / self.pairs if self.pairs else math.nan

    def degenerate(self) -> bool:
        """Whether voxel IoU cannot grade overlap with this depth and voxel size (enough pairs seen)."""
        if self.pairs < MIN_PAIRS_TO_JUDGE:
            return False
        return self.degenerate_share >= DEGENERATE_SHARE or self.median_occupied_voxels <= DEGENERATE_VOXELS

    def summary(self) -> dict[str, float]:
        """The counts and the derived figures as plain numbers (for JSON, properties and tables)."""
        counts = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "occupied_voxels"
        }
        return {
            **counts,
            "depth_validity": self.depth_validity,
            "median_occupied_voxels": self.median_occupied_voxels,
            "degenerate_share": self.degenerate_share,
        }

    def describe(self) -> str:
        """One line: 'empty clouds 3 of 120 detections, 0 of 97 tracks; depth valid 98.1 %; ...'."""
        parts = [
            f"empty clouds {self.empty_detections} of {self.detections} detections, "
            f"{self.empty_tracks} of {self.tracks} tracks",
            f"depth valid {100 * self.depth_validity:.1f} %" if self.pixels else "no depth pixels",
            f"median {self.median_occupied_voxels:g} voxels per object" if self.occupied_voxels else "",
            (
                f"overlapping pairs {self.pairs}: {100 * self.pairs_zero / self.pairs:.0f} % at voxel IoU 0, "
                f"{100 * self.pairs_one / self.pairs:.0f} % at 1"
            )
            if self.pairs
            else "no overlapping pairs",
        ]
        return "; ".join(p for p in parts if p)
