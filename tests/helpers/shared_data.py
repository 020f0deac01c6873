"""Where ../shared lives: the real MOT sequences, reference outputs and ONNX models some tests read.

A test that needs a file there says so with `@pytest.mark.shared("mot15", "TUD-Campus")` (parts of a path
below SHARED_DATA); conftest skips it, naming the path, when a fresh clone has no ../shared.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("GRASP_SHARED", REPO.parent / "shared"))
SHARED_DATA = SHARED / "data"
MOT15 = SHARED_DATA / "mot15"
REFERENCE = SHARED_DATA / "reference"
MODELS = SHARED_DATA / "models"
