"""Headless Chromium for tests of the HTML reports: which images of a page the browser decoded, and what a
script finds in the page as the browser laid it out."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
NO_CHROMIUM = "no chromium binary (CI installs it: apt-get install -y chromium)"

# Once the page has loaded, count its images and those the browser could not decode.
_IMAGES = (
    "const images = [...document.images];"
    " const broken = images.filter(i => !(i.complete && i.naturalWidth > 0)).length;"
    " return [images.length, broken];"
)


def run_in_page(page: Path, scratch: Path, script: str) -> Any:
    """What the JavaScript function body `script` returns (JSON-able) when run on the HTML file `page`
    in headless Chromium once it has loaded; the page is copied with the script into `scratch` (beside
    nothing it links to: the reports embed everything)."""
    assert CHROMIUM is not None
    scratch.mkdir(parents=True, exist_ok=True)
    copy = scratch / f"checked-{page.name}"
    check = (
        "<script>window.addEventListener('load', () => { const result = (() => {"
        f"{script}"
        "})(); document.body.setAttribute('data-result', JSON.stringify(result)); });</script>"
    )
    copy.write_text(page.read_text().replace("</body>", check + "</body>"))
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    command += ["--disable-component-update", "--disable-sync", "--no-first-run"]
    command += [f"--user-data-dir={scratch / 'profile'}", "--virtual-time-budget=10000", "--dump-dom"]
    dom = subprocess.run(
        [*command, copy.as_uri()], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    found = re.search(r'data-result="([^"]*)"', dom)
    assert found is not None, "the page's load handler did not run"
    return json.loads(html.unescape(found.group(1)))


def loaded_images(page: Path, scratch: Path) -> tuple[int, int]:
    """(images, images not loaded) of the HTML file `page` in headless Chromium."""
    images, broken = run_in_page(page, scratch, _IMAGES)
    return int(images), int(broken)


def screenshot(page: Path, out: Path, scratch: Path, width: int, height: int) -> None:
    """A PNG of the HTML file `page` in a headless Chromium window of width x height pixels."""
    assert CHROMIUM is not None
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run"]
    command += [f"--user-data-dir={scratch / 'profile'}", f"--window-size={width},{height}"]
    command += [f"--screenshot={out}", page.as_uri()]
    subprocess.run(command, capture_output=True, timeout=120, check=True)
