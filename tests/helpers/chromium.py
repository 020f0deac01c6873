"""Headless Chromium for tests of the HTML reports: which images of a page the browser decoded."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
NO_CHROMIUM = "no chromium binary (CI installs it: apt-get install -y chromium)"

# Once the page has loaded, count its images and those the browser could not decode.
_CHECK = (
    "<script>window.addEventListener('load', () => { const images = [...document.images];"
    " const broken = images.filter(i => !(i.complete && i.naturalWidth > 0)).length;"
    " document.body.setAttribute('data-images', images.length + ':' + broken); });</script>"
)


def loaded_images(page: Path, scratch: Path) -> tuple[int, int]:
    """(images, images not loaded) of the HTML file `page` in headless Chromium; the page is copied
    with a checking script into `scratch` (beside nothing it links to: the images are embedded)."""
    assert CHROMIUM is not None
    scratch.mkdir(parents=True, exist_ok=True)
    copy = scratch / f"checked-{page.name}"
    copy.write_text(page.read_text().replace("</body>", _CHECK + "</body>"))
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    command += ["--disable-component-update", "--disable-sync", "--no-first-run"]
    command += [f"--user-data-dir={scratch / 'profile'}", "--virtual-time-budget=10000", "--dump-dom"]
    dom = subprocess.run(
        [*command, copy.as_uri()], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    found = re.search(r'data-images="(\d+):(\d+)"', dom)
    assert found is not None, "the page's load handler did not run"
    return int(found.group(1)), int(found.group(2))
