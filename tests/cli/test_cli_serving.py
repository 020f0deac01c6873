"""`view --web` and `report --serve` as real processes (issue 25, items 6-8): the ports they print are the
ones they listen on, a taken or impossible port is one line before anything says "serving", a report
name with spaces or non-ASCII letters is served, the served pages have Rerun's analytics off, and Ctrl-C,
SIGTERM and SIGHUP end them with 130, 143 and 129, leaving no Rerun server running and no temporary
folder behind."""

from __future__ import annotations

import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from grasp_viewer.recording.writer import RecordingWriter
from grasp_viewer.report.diff_report import write_report
from grasp_viewer.triage.service import diff_recordings
from tests.helpers.paused_run import ignoring
from tests.helpers.processes import alive, descendants, listening_sockets
from tests.helpers.turnback import RUNS, record_scene, traced_scene
from tests.helpers.walkers import traced_run

pytestmark = pytest.mark.slow

SERVING = re.compile(r"grasp-viewer: serving (?:the web viewer at )?(http://\S+)")
STOPS = [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = traced_run(frames=3)
    path = tmp_path_factory.mktemp("serving") / "walkers.rrd"
    config = run.config.to_dict()
    with RecordingWriter(path, sequence=run.sequence, config=config, camera=run.camera) as writer:
        for frame in run.frames:
            writer.log_frame(frame.index, frame.result.trace)
    return path


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A diff report whose file name has a space and a non-ASCII letter, beside its recordings."""
    folder = tmp_path_factory.mktemp("served report")
    paths = [
        record_scene(traced_scene()[name], folder / f"turnback__{name}.rrd", mode="light") for name in RUNS
    ]
    compared = diff_recordings(*paths)
    path = folder / "dé mo report.html"
    write_report(path, compared.report, compared.frames, compared.no_images, compared.linked_recordings)
    return path


@pytest.fixture
def scratch(tmp_path: Path) -> Path:
    """The served command's temporary folder (TMPDIR), to see what it leaves there."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    return folder


def start(scratch: Path, *arguments: str | Path) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "grasp_viewer", *map(str, arguments)]
    environment = {**os.environ, "TMPDIR": str(scratch), "BROWSER": "true"}  # no browser window
    pipe = subprocess.PIPE
    return subprocess.Popen(
        command, stdout=pipe, stderr=pipe, text=True, env=environment, preexec_fn=ignoring(())
    )


def serving_url(process: subprocess.Popen[str], timeout_s: float = 120.0) -> str:
    """The URL the command prints once it serves (it must not end first)."""
    assert process.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([process.stdout], [], [], 0.5)
        if ready:
            line = process.stdout.readline()
            found = SERVING.search(line)
            if found:
                return found.group(1)
        assert process.poll() is None, f"ended with {process.returncode}: {process.communicate()[1]}"
    raise AssertionError("it never said it was serving")


def stop(process: subprocess.Popen[str], signum: int) -> tuple[int, str]:
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    return process.returncode, err


@pytest.fixture
def ended() -> Iterator[list[subprocess.Popen[str]]]:
    """Processes a test started, killed at its end if still running."""
    started: list[subprocess.Popen[str]] = []
    yield started
    for process in started:
        if process.poll() is None:
            process.kill()
            process.wait()


def get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=30) as answer:
        return answer.status, answer.read()


@pytest.mark.parametrize(("signum", "code"), STOPS)
def test_view_web_serves_what_it_prints_and_leaves_nothing_running(
    recording: Path, scratch: Path, ended: list, signum: int, code: int
) -> None:
    process = start(scratch, "view", recording, "--web", "--web-port", "0")
    ended.append(process)
    url = serving_url(process)
    parsed = urllib.parse.urlsplit(url)
    assert parsed.hostname == "127.0.0.1" and parsed.port not in (None, 0)
    assert urllib.parse.parse_qs(parsed.query)["analytics"] == ["off"]
    status, page = get(url)
    assert status == 200 and b'<meta name="rerun-analytics" content="off"' in page
    children = descendants(process.pid)
    listening = listening_sockets(children)
    assert parsed.port in {port for _, port in listening}
    assert {address for address, _ in listening} == {"127.0.0.1"}
    assert [p.name[:12] for p in scratch.iterdir()] == ["grasp-serve-"]
    returned, err = stop(process, signum)
    assert returned == code, err
    assert "Traceback" not in err, err
    time.sleep(0.5)
    assert [pid for pid in children if alive(pid)] == []
    assert list(scratch.iterdir()) == []


def test_two_web_viewers_at_once_and_a_taken_port(recording: Path, scratch: Path, ended: list) -> None:
    first = start(scratch, "view", recording, "--web")
    ended.append(first)
    first_url = serving_url(first)
    second = start(scratch, "view", recording, "--web")  # the default port is taken: a free one
    ended.append(second)
    second_url = serving_url(second)
    assert urllib.parse.urlsplit(first_url).port != urllib.parse.urlsplit(second_url).port
    assert get(second_url)[0] == 200
    taken = str(urllib.parse.urlsplit(first_url).port)
    third = start(scratch, "view", recording, "--web", "--web-port", taken)
    out, err = third.communicate(timeout=60)
    assert third.returncode == 2 and "serving" not in out
    assert err.strip().splitlines() == [
        f"grasp-viewer: error: --web-port {taken}: cannot listen on 127.0.0.1:{taken} (in use); "
        "0 picks a free port"
    ]
    for process in (first, second):
        assert stop(process, signal.SIGTERM)[0] == 143
    assert list(scratch.iterdir()) == []


@pytest.mark.parametrize(("signum", "code"), STOPS)
def test_a_report_named_with_spaces_and_accents_is_served_and_stops_cleanly(
    report: Path, scratch: Path, ended: list, signum: int, code: int
) -> None:
    process = start(scratch, "report", report, "--serve", "--serve-port", "0")
    ended.append(process)
    url = serving_url(process)
    assert url.endswith("/d%C3%A9%20mo%20report.html")
    status, page = get(url)
    assert status == 200 and page == report.read_bytes()
    children = descendants(process.pid)
    assert len(children) >= 2  # the catalog server and the web viewer
    returned, err = stop(process, signum)
    assert returned == code, err
    assert "Traceback" not in err, err
    time.sleep(0.5)
    assert [pid for pid in children if alive(pid)] == []
    assert list(scratch.iterdir()) == []


@pytest.mark.parametrize("port", ["70000", "-1"])
@pytest.mark.parametrize("command", ["report", "diff"])
def test_a_port_that_is_not_one_is_one_line(report: Path, scratch: Path, command: str, port: str) -> None:
    target = report if command == "report" else "demo"
    process = start(scratch, command, target, "--serve", "--serve-port", port)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--serve-port" in lines[0], err
    assert "serving" not in out


def test_a_taken_report_port_fails_before_the_diff_runs(scratch: Path, tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        process = start(scratch, "diff", "demo", "--out", tmp_path / "out", "--serve", "--serve-port", port)
        _, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err.strip().splitlines() == [
        f"grasp-viewer: error: --serve-port {port}: cannot listen on 127.0.0.1:{port} (in use); "
        "0 picks a free port"
    ]
    assert not (tmp_path / "out").exists()
