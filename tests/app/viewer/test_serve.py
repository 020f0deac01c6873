"""The served report: it answers on 127.0.0.1 and on no other interface, its event links redirect to the
web viewer at the recording's segment and frame, and the viewer URLs are built as Rerun reads them, with
its analytics off."""

from __future__ import annotations

import socket
import urllib.parse
from pathlib import Path

import pytest
import rerun as rr

from grasp_viewer.report.diff_report import write_report
from grasp_viewer.triage.service import diff_recordings
from grasp_viewer.viewer.links import (
    linked_recordings,
    report_link,
    segment_url,
    time_fragment,
    view_command_line,
    web_viewer_url,
)
from tests.helpers.chromium import CHROMIUM, NO_CHROMIUM
from tests.helpers.served_report import get, served
from tests.helpers.turnback import RUNS, record_scene, scene_comparison, traced_scene
from tests.helpers.web_viewer import (
    BLUEPRINT_DATASET,
    HAS_PLAYWRIGHT,
    NO_BLUEPRINT,
    NO_PLAYWRIGHT,
    RECORDING_STREAMED,
    click_into_viewer,
)


def test_urls_for_a_frame() -> None:
    assert time_fragment(31) == "#when=frame@31"
    url = segment_url("rerun+http://127.0.0.1:5000", "ABC", "demo__diff", 31)
    assert url == "rerun+http://127.0.0.1:5000/dataset/ABC?segment_id=demo__diff#when=frame@31"
    page = web_viewer_url("http://127.0.0.1:9090", url)
    assert page.startswith("http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A5000%2Fdataset")
    query = urllib.parse.parse_qs(urllib.parse.urlsplit(page).query)
    assert query["url"] == [url] and query["analytics"] == ["off"]
    assert view_command_line(Path("out/a b.rrd"), 7) == "grasp-viewer view 'out/a b.rrd' --frame 7"
    assert report_link(Path("x/demo__diff.rrd"), 31) == "open?recording=demo__diff.rrd&frame=31"


def other_address() -> str | None:
    """An address of this machine that is not loopback (None without one)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect(("10.255.255.255", 1))  # no packet is sent: this only picks a route
            address = probe.getsockname()[0]
        except OSError:
            return None
    return None if address.startswith("127.") else address


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("served")
    paths = [
        record_scene(traced_scene()[name], folder / f"turnback__{name}.rrd", mode="light") for name in RUNS
    ]
    compared = diff_recordings(*paths)
    path = folder / "turnback__diff.html"
    write_report(path, compared.report, compared.frames, compared.no_images, compared.linked_recordings)
    return path


def test_the_served_report_links_each_switch_to_the_viewer_at_its_frame(report: Path) -> None:
    html = report.read_text()
    assert [p.name for p in linked_recordings(html, report.parent)] == [f"turnback__{n}.rrd" for n in RUNS]
    with served(report) as (port, services):
        page = get(port, "/")
        assert page.status == 200 and page.read().decode() == html
        # A switch links to where it was decided (SwitchEvent.decision_frame), not where CLEAR counts it.
        events = [(n, e) for n in RUNS for e in scene_comparison().runs[n].events]
        assert events and any(e.decision_frame != e.frame for _, e in events)
        switches = [(n, e.decision_frame) for n, e in events]
        for run, frame in switches:
            link = report_link(report.parent / f"turnback__{run}.rrd", frame)
            assert f'href="{link.replace("&", "&amp;")}"' in html
            answer = get(port, "/" + link)
            assert answer.status == 302
            target = answer.getheader("Location")
            assert target == services.url(f"turnback__{run}.rrd", frame)
            data = urllib.parse.parse_qs(urllib.parse.urlsplit(target).query)["url"][0]
            dataset = services.dataset_ids[f"turnback__{run}.rrd"]
            assert data.startswith(f"{services.catalog}/dataset/{dataset}?segment_id=")
            assert data.endswith(f"#when=frame@{frame}")
        viewer = get(services.viewer_port, "/")
        page = viewer.read()
        assert viewer.status == 200 and b"re_viewer" in page
        # The page takes its analytics mode from the server, which has settings of its own with them off.
        assert b'<meta name="rerun-analytics" content="off"' in page
        assert get(port, "/open?recording=../secret.rrd&frame=1").status == 404
        assert get(port, "/turnback__iou2d.rrd").status == 404  # only the page and its links are served
        address = other_address()
        if address is not None:
            for listening in (port, services.viewer_port, services.catalog_port):
                with pytest.raises(OSError), socket.create_connection((address, listening), timeout=2):
                    pass


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
@pytest.mark.skipif(not HAS_PLAYWRIGHT, reason=NO_PLAYWRIGHT)
def test_a_click_in_headless_chromium_opens_the_web_viewer_at_the_switch_with_the_recordings_layout(
    report: Path,
) -> None:
    run, switch = next((n, s) for n in RUNS for s in traced_scene()[n].switches)
    with served(report) as (port, services):
        landing = click_into_viewer(f"http://127.0.0.1:{port}/")
        segment = services.url(f"turnback__{run}.rrd", switch.frame)
    assert landing.link == report_link(report.parent / f"turnback__{run}.rrd", switch.frame)
    assert landing.url == segment  # the browser followed the redirect to the web viewer page
    data = urllib.parse.parse_qs(urllib.parse.urlsplit(segment).query)["url"][0]
    assert landing.said(f"Opening URL: RedapDataset({data})"), "the viewer did not open the segment"
    # The recording's own blueprint (the layout RecordingWriter embeds) reaches the web viewer as its
    # dataset's default blueprint: without it the catalog server sends none and the viewer lays out
    # the views itself.
    assert landing.said(BLUEPRINT_DATASET) and not landing.said(NO_BLUEPRINT)
    reader = rr.chunk.RrdReader(report.parent / f"turnback__{run}.rrd")
    embedded = sum(1 for _ in reader.stream(store=reader.blueprints()[0]))
    assert landing.blueprint_chunks() == embedded
    assert landing.said(RECORDING_STREAMED), "the viewer streamed no recording"
