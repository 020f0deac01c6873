"""Shared test fixtures: where ../shared lives, and a skip marker for tests that need it."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")
# Torch's OpenMP threads spin while waiting unless told not to; on 2 shared cores that slows everything.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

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


@pytest.fixture(scope="session", autouse=True)
def rerun_analytics_off() -> None:
    """Rerun's viewer and CLI collect usage data unless switched off; tests switch it off."""
    rerun = shutil.which("rerun")
    if rerun is not None:
        subprocess.run([rerun, "analytics", "disable"], capture_output=True, timeout=60, check=False)
