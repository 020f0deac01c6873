"""A click in a served report, followed in headless Chromium (driven by Playwright) into the Rerun web
viewer: what the browser landed on and what the viewer said while it loaded the recording.

Also a script, for the README's screenshot of the web viewer at a switch:

    python -m tests.helpers.web_viewer REPORT.html OUT.png [K] [SECONDS]

serves REPORT.html as `grasp-viewer report --serve` does, clicks its K-th event link (default 1) and saves
what the viewer shows SECONDS (default 30) after the recording has streamed in: the software rasteriser
draws the first frames slowly, more so on a busy machine.
"""

from __future__ import annotations

import importlib.util
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tests.helpers.chromium import CHROMIUM

NO_PLAYWRIGHT = "no playwright (pip install playwright; it drives the system Chromium)"
HAS_PLAYWRIGHT = importlib.util.find_spec("playwright") is not None

# WebGL through SwiftShader: a headless machine has no GPU, and the viewer needs WebGL2 or WebGPU.
_ARGUMENTS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--ignore-gpu-blocklist",
]
# What the web viewer logs (its console runs at debug level) as it streams a segment: the dataset's
# blueprint (or "No blueprint dataset found", and then Rerun's automatic layout), then the recording.
BLUEPRINT_DATASET = "Streaming blueprint dataset"
NO_BLUEPRINT = "No blueprint dataset found"
BLUEPRINT_STREAMED = "Streaming StoreId(Blueprint"
RECORDING_STREAMED = "Streaming StoreId(Recording"
_CHUNKS = re.compile(r"num_chunks=(\d+)")


@dataclass
class Landing:
    """Where a click took the browser, and the viewer's console lines until the recording streamed."""

    link: str
    url: str
    console: list[str]

    def said(self, text: str) -> bool:
        return any(text in line for line in self.console)

    def blueprint_chunks(self) -> int | None:
        """How many chunks of blueprint the viewer downloaded (None: it streamed no blueprint)."""
        after = [i for i, line in enumerate(self.console) if BLUEPRINT_STREAMED in line]
        for line in self.console[after[0] :] if after else []:
            found = _CHUNKS.search(line)
            if found:
                return int(found.group(1))
        return None


def click_into_viewer(
    report_url: str,
    *,
    link_index: int = 0,
    screenshot: Path | None = None,
    timeout_s: float = 180.0,
    settle_s: float = 30.0,
) -> Landing:
    """Open the report, click its link_index-th event link, and wait until the web viewer has streamed
    the recording's blueprint and data (or timeout_s). With `screenshot`, wait a while longer for the
    images to arrive and save the page."""
    from playwright.sync_api import sync_playwright

    console: list[str] = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=_ARGUMENTS)
        try:
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.on("console", lambda message: console.append(message.text))
            page.goto(report_url)
            link = page.locator('a[href^="open?"]').nth(link_index)
            href = str(link.get_attribute("href"))
            # The page the redirect led to (the viewer rewrites its address bar as it loads).
            with page.expect_navigation() as navigation:
                link.click()
            landing = Landing(link=href, url=str(navigation.value.url), console=console)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and not landing.said(RECORDING_STREAMED):
                page.wait_for_timeout(500)
            if screenshot is not None:
                page.wait_for_timeout(settle_s * 1000)  # the software rasteriser draws slowly
                page.screenshot(path=str(screenshot))
            return Landing(link=landing.link, url=landing.url, console=list(console))
        finally:
            browser.close()


def main(report: str, output: str, number: str = "1", seconds: str = "30") -> None:
    from tests.helpers.served_report import served

    with served(Path(report)) as (port, _services):
        landing = click_into_viewer(
            f"http://127.0.0.1:{port}/",
            link_index=int(number) - 1,
            screenshot=Path(output),
            settle_s=float(seconds),
        )
    print(f"{landing.link} -> {landing.url}\n{output}")


if __name__ == "__main__":
    main(*sys.argv[1:])
