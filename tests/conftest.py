"""Shared test fixtures: where ../shared lives, and a skip marker for tests that need it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GRASP_SHARED", REPO.parent / "shared"))
SHARED_DATA = SHARED / "data"
MOT15 = SHARED_DATA / "mot15"
REFERENCE = SHARED_DATA / "reference"
MODELS = SHARED_DATA / "models"


def needs_shared(*parts: str) -> pytest.MarkDecorator:
    """Skip unless the file or folder ../shared/data/<parts> exists (a fresh clone has no ../shared)."""
    path = SHARED_DATA.joinpath(*parts)
    return pytest.mark.skipif(
        not path.exists(), reason=f"needs {path} (shared MOT data is not in a fresh clone)"
    )
