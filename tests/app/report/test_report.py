"""The HTML failure report: it says what the diff says, its images are real, and a browser shows them."""

from __future__ import annotations

import base64
import dataclasses
import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from grasp_viewer.recording.frame_view import FrameSource, FrameView
from grasp_viewer.report.crops import CROP_HEIGHT, crop_region, render_crop
from grasp_viewer.report.diff_report import render_report, write_report
from grasp_viewer.triage.service import ComparedRuns, diff_recordings
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM, loaded_images
from tests.helpers.report_html import parse
from tests.helpers.turnback import RUNS, record_scene, traced_scene

IMAGES_PER_CARD = 2 * len(RUNS) + 1
"""Before and switch crops of each run, and the depth crop."""


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> ComparedRuns:
    folder = tmp_path_factory.mktemp("report-recordings")
    paths = [record_scene(traced_scene()[name], folder / f"turnback__{name}.rrd") for name in RUNS]
    return diff_recordings(*paths)


@pytest.fixture(scope="module")
def report(compared: ComparedRuns, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("report") / "turnback__diff.html"
    write_report(path, compared.report, compared.frames)
    return path


def test_the_report_agrees_with_the_diff(compared: ComparedRuns, report: Path) -> None:
    diff = compared.report
    parsed = parse(report.read_text())
    rows = [
        (r["data-run"], int(r["data-frame"]), int(r["data-gt"]), int(r["data-prev"]), int(r["data-new"]))
        for r in parsed.events
    ]
    assert rows == [
        (e.run, e.frame, e.gt_id, e.prev_track_id, e.new_track_id)
        for run in diff.runs.values()
        for e in run.events
    ]
    assert [r["data-only"] == "1" for r in parsed.events] == [
        e.only_in_run for run in diff.runs.values() for e in run.events
    ]
    cards = [(c["data-run"], int(c["data-frame"]), int(c["data-gt"])) for c in parsed.cards]
    assert cards == [(e.run, e.frame, e.gt_id) for name in RUNS for e in diff.only_in[name]]
    for name in RUNS:
        assert parsed.counts[("idsw", name)] == str(diff.runs[name].idsw)
        assert parsed.counts[("only", name)] == str(len(diff.only_in[name]))
    assert parsed.card_images == [IMAGES_PER_CARD] * len(cards)


class LoggedFrames:
    """A FrameSource that notes the frames asked of it (first asks only: a repeat is the LRU's)."""

    def __init__(self, frames: FrameSource) -> None:
        self.frames = frames
        self.asked: list[tuple[str, int]] = []

    def view(self, run: str, frame: int) -> FrameView | None:
        if (run, frame) not in self.asked:
            self.asked.append((run, frame))
        return self.frames.view(run, frame)


def test_cards_are_rendered_reading_each_recording_forwards(compared: ComparedRuns) -> None:
    """Listed in the report's order, but read in frame order: here the first card's switch is later than
    the second's, and reading it first would send every cursor back to the start."""
    diff = compared.report
    late, early = diff.only_in["voxel"][0], diff.only_in["iou2d"][0]
    assert late.frame > early.frame
    swapped = dataclasses.replace(diff, only_in={"iou2d": (late,), "voxel": (early,)})
    logged = LoggedFrames(compared.frames)
    html = render_report(swapped, logged)
    for run in RUNS:
        frames = [frame for name, frame in logged.asked if name == run]
        assert frames == sorted(frames) and len(frames) == 3  # before (shared), both switches
    cards = [(c["data-run"], int(c["data-frame"])) for c in parse(html).cards]
    assert cards == [(late.run, late.frame), (early.run, early.frame)]
    assert html == render_report(swapped, compared.frames)


def test_every_image_is_an_embedded_jpeg(report: Path) -> None:
    parsed = parse(report.read_text())
    assert parsed.images
    for source in parsed.images:
        prefix = "data:image/jpeg;base64,"
        assert source.startswith(prefix)
        image = Image.open(io.BytesIO(base64.b64decode(source[len(prefix) :])))
        image.load()
        assert image.height == CROP_HEIGHT and image.width > 0


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_headless_chromium_loads_every_image(report: Path, tmp_path: Path) -> None:
    assert loaded_images(report, tmp_path) == (len(parse(report.read_text()).images), 0)


def test_without_images_the_report_says_why(compared: ComparedRuns) -> None:
    diff = compared.report
    text = render_report(diff, None, "no images: --record off")
    parsed = parse(text)
    assert not parsed.images and len(parsed.cards) == sum(len(v) for v in diff.only_in.values())
    # Once in the summary, once per card.
    assert text.count("no images: --record off") == len(parsed.cards) + 1


def test_light_recordings_have_no_images_and_say_so(tmp_path: Path) -> None:
    paths = [record_scene(traced_scene()[name], tmp_path / f"{name}.rrd", mode="light") for name in RUNS]
    compared = diff_recordings(*paths)
    assert (
        compared.no_images == "no images: the recording of iou2d, voxel is light (no images, depth or masks)"
    )
    text = render_report(compared.report, compared.frames, compared.no_images)
    assert not parse(text).images and compared.no_images in text


def test_crops_are_scaled_to_a_fixed_height_around_the_boxes() -> None:
    rgb = np.zeros((240, 320, 3), np.uint8)
    masks = np.zeros((240, 320), np.uint16)
    masks[50:100, 100:120] = 7
    view = FrameView(rgb, None, masks, np.array([[100.0, 50.0, 120.0, 100.0]]), np.array([7]))
    region = crop_region([view.boxes[0]], (240, 320))
    assert region is not None
    x0, y0, x1, y1 = region
    assert x0 < 100 and y0 < 50 and x1 > 120 and y1 > 100
    crop = render_crop(view, region, highlight_row=0)
    assert crop.shape[0] == CROP_HEIGHT and crop.dtype == np.uint8
    # The mask is blended in: the crop is no longer black where the track's pixels are.
    assert crop.max() > 0
    assert crop_region([], (240, 320)) is None
