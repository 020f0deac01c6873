"""The whole diff flow on real footage: TUD-Stadtmitte with the offline perception (public Faster R-CNN
detections, box-height depth, GrabCut masks, OSNet ReID) on its first frames: the causes are printed,
the report opens in headless Chromium with every image loaded, and each link answers when served."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_viewer.triage.model import CAUSE_CODES, CAUSES
from grasp_viewer.viewer.links import linked_recordings
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM, loaded_images
from tests.helpers.console_tables import cell_text
from tests.helpers.counterfactuals import check_counterfactuals
from tests.helpers.report_html import parse
from tests.helpers.served_report import get, served
from tests.helpers.shared_data import MODELS, MOT15

pytestmark = [pytest.mark.slow, pytest.mark.shared("mot15", "TUD-Stadtmitte")]

SEQUENCE = MOT15 / "TUD-Stadtmitte"
FRAMES = 179
"""The whole sequence (GrabCut is slow, about 0.25 s a frame here). The first ID switches (both runs) are
at frame 43; the first that only one run makes (a card with images) at frame 86."""


@pytest.fixture(scope="module")
def diffed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """(the report, stdout) of `diff TUD-Stadtmitte` with the offline perception."""
    out = tmp_path_factory.mktemp("tud")
    command = [sys.executable, "-m", "grasp_viewer", "diff", str(SEQUENCE), "--frames", str(FRAMES)]
    command += ["--out", str(out), "--json", str(out / "diff.json"), "--no-progress"]
    command += ["--detector", "file", "--detections", str(SEQUENCE / "det" / "det_sort_frcnn.txt")]
    command += ["--depth", "box-height", "--masks", "grabcut", "--reid", "onnx"]
    command += ["--reid-model", str(MODELS / "reid" / "osnet_x0_25_msmt17.onnx")]
    env = {**os.environ, "RERUN_ANALYTICS": "0", "COLUMNS": "80"}
    env["GRASP_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    # Named by the providers chosen and a digest of the files given (output_names).
    (report,) = out.glob(
        f"TUD-Stadtmitte__detector-file_depth-box-height_masks-grabcut_reid-onnx_frames-{FRAMES}_*__diff.html"
    )
    return report, done.stdout


def test_the_causes_are_printed(diffed: tuple[Path, str]) -> None:
    report, stdout = diffed
    runs = json.loads((report.parent / "diff.json").read_text())["runs"]
    causes = {e["cause"]["cause"] for run in runs.values() for e in run["events"]}
    assert causes, f"no ID switch in {FRAMES} frames: nothing to explain"
    legend = cell_text(stdout, "causes of the ID switches", 0)
    for cause in causes:
        assert f"{CAUSE_CODES[cause]}: {CAUSES[cause]}" in legend


def test_every_switch_has_a_verdict_per_cue_in_80_columns(diffed: tuple[Path, str]) -> None:
    """Each switch's counterfactual per cue, the run's own cue reproducing it, the aggregates adding up;
    printed in 80 columns with nothing cut."""
    report, stdout = diffed
    payload = json.loads((report.parent / "diff.json").read_text())
    assert check_counterfactuals(payload, stdout) > 0
    assert max(len(line) for line in stdout.splitlines()) <= 80 and "…" not in stdout


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_headless_chromium_loads_every_image(diffed: tuple[Path, str], tmp_path: Path) -> None:
    report, _ = diffed
    images = len(parse(report.read_text()).images)
    assert images > 0, f"the report of {FRAMES} frames has no images: the check would prove nothing"
    assert loaded_images(report, tmp_path) == (images, 0)


def test_every_link_answers_when_served(diffed: tuple[Path, str]) -> None:
    report, _ = diffed
    html = report.read_text()
    links = parse(html).events
    assert links, "no switch rows to link"
    recordings = linked_recordings(html, report.parent)
    recording = report.with_suffix(".rrd").name
    assert [p.name for p in recordings] == [recording]
    with served(report) as (port, services):
        for event in links:
            path = f"/open?recording={recording}&frame={event['data-decided']}"
            assert path.replace("&", "&amp;")[1:] in html
            answer = get(port, path)
            assert answer.status == 302
            target = answer.getheader("Location")
            assert target == services.url(recording, int(event["data-decided"]))
        assert get(services.viewer_port, "/").status == 200
