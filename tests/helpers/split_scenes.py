"""The small benchmark split the split-diff tests export and diff: two synthetic scenes as MOT folders, and
the offline perception such a folder has without models."""

from __future__ import annotations

SCENES = ("approach", "crossing")
"""Sorted: the split's order. crossing makes an ID switch in 20 frames with this perception."""
# The offline perception a MOT folder has without models (depth and masks of the export are per
# sequence, which --depth-dir cannot name for a split); box masks keep the test fast.
PERCEPTION = ("--detector", "public", "--depth", "box-height", "--masks", "box", "--reid", "none")
DIFF_STEM = "{}__detector-public_depth-box-height_masks-box_reid-none__diff"
"""A sequence's diff outputs with PERCEPTION, less the suffix: the name says the providers chosen."""
