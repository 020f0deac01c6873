"""The report's pictures alone (the identity timelines and the switches per 50 frames) as a PNG, as
headless Chromium draws them. Also a script, for the screenshot in docs/:

    python -m tests.helpers.report_pictures REPORT.html OUT.png

The page is copied with a style that hides everything but the pictures, drawn in a tall window, cut
below the pictures and stored with a palette (the pictures are flat colours: a few tens of KB).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from tests.helpers.chromium import screenshot

PICTURES_ONLY = "<style>body > :not(#pictures) { display: none !important; }</style>"
WIDTH, HEIGHT = 1400, 6000
"""The window: wide enough for a timeline, taller than the pictures of a long sequence's objects."""
MARGIN = 24


def pictures_png(report: Path, out: Path) -> np.ndarray:
    """Write the PNG to `out`; the (H, W, 3) picture as drawn."""
    with tempfile.TemporaryDirectory() as scratch:
        copy = Path(scratch) / report.name
        copy.write_text(report.read_text().replace("</head>", PICTURES_ONLY + "</head>"))
        drawn = Path(scratch) / "drawn.png"
        screenshot(copy, drawn, Path(scratch), WIDTH, HEIGHT)
        image = np.asarray(Image.open(drawn).convert("RGB"))
    rows = np.flatnonzero((image < 250).any(axis=(1, 2)))
    bottom = min(image.shape[0], int(rows.max(initial=0)) + MARGIN)
    picture = image[:bottom]
    Image.fromarray(picture).quantize(colors=128).save(out, optimize=True)
    return picture


def main(report: str, out: str) -> None:
    pictures_png(Path(report), Path(out))


if __name__ == "__main__":
    main(*sys.argv[1:])
