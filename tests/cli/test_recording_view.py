"""`grasp-viewer view`: the viewer command line, opening at a frame or an event, and bad recordings and
flags refused before any viewer starts."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import ClassVar

import pytest
import typer
from PIL import Image
from typer.testing import CliRunner

from grasp_viewer.commands import view
from grasp_viewer.recording.writer import RecordingWriter
from tests.helpers.processes import HAS_VULKAN, descendants, listening_sockets
from tests.helpers.walkers import traced_run
from tracker.errors import InputError


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = traced_run(frames=3)
    path = tmp_path_factory.mktemp("view") / "walkers.rrd"
    with RecordingWriter(
        path, sequence=run.sequence, config=run.config.to_dict(), camera=run.camera
    ) as writer:
        for frame in run.frames:
            writer.log_frame(frame.index, frame.result.trace, image=frame.image, depth=frame.inputs.depth)
    return path


@pytest.fixture
def app() -> typer.Typer:
    app = typer.Typer()
    view.register(app)
    app.command("other")(lambda: None)  # keeps `view` a named subcommand, as in the real CLI
    return app


@pytest.fixture
def launched(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    calls: list[list[str]] = []

    class FakeViewer:
        def __init__(self, command: list[str], **_: object) -> None:
            calls.append(command)

        def wait(self) -> int:
            return 0

        def poll(self) -> int:
            return 0

    monkeypatch.setattr(view.subprocess, "Popen", FakeViewer)
    return calls


def test_the_bundled_viewer_is_the_sdks_own_version() -> None:
    """The viewer (native and web) and the servers are the installed rerun-sdk's own binary."""
    import rerun as rr

    binary = view.rerun_binary()
    assert binary.is_file() and binary.name == "rerun"
    version = subprocess.run([str(binary), "--version"], capture_output=True, text=True, check=True)
    assert version.stdout.split()[:2] == ["rerun-cli", rr.__version__]


def test_native_and_web_command_lines(recording: Path) -> None:
    native = view.viewer_command(recording, memory_limit=None)
    assert native[1:] == ["--bind", "127.0.0.1", str(recording)]
    at_frame = view.viewer_command(recording, memory_limit=None, control_port=9123)
    assert at_frame[1:] == ["--bind", "127.0.0.1", "--port", "9123", str(recording)]
    web = view.web_viewer_arguments(recording, 9191, 9877, memory_limit="2GB")
    assert web == [
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        "9191",
        "--port",
        "9877",
        "--memory-limit",
        "2GB",
        str(recording.resolve()),
    ]


def test_view_opens_a_good_recording(app: typer.Typer, recording: Path, launched: list[list[str]]) -> None:
    result = CliRunner().invoke(app, ["view", str(recording)])
    assert result.exit_code == 0, result.output
    assert launched == [view.viewer_command(recording, memory_limit=None)]


@pytest.mark.parametrize("content", [None, b"not a recording\n"])
def test_view_refuses_missing_and_corrupt_files(
    app: typer.Typer, tmp_path: Path, launched: list[list[str]], content: bytes | None
) -> None:
    path = tmp_path / "broken.rrd"
    if content is not None:
        path.write_bytes(content)
    result = CliRunner().invoke(app, ["view", str(path)])
    assert isinstance(result.exception, InputError)
    message = str(result.exception)
    assert str(path) in message and "\n" not in message
    assert launched == []


def test_every_option_has_help_with_its_default(app: typer.Typer) -> None:
    help_text = CliRunner().invoke(app, ["view", "--help"], env={"COLUMNS": "200"}).output
    assert "--web " in help_text and "Default: the native viewer." in help_text
    assert "--web-port" in help_text and "default 9090, or a free one when it is taken" in help_text
    assert "--memory-limit" in help_text and "75% of RAM" in help_text


class FakeClient:
    """ViewerClient's connect / get_state / set_time, loading for the first two polls."""

    polls = 0
    seeks: ClassVar[list[tuple[str, int, str]]] = []

    @classmethod
    def connect(cls, url: str) -> FakeClient:
        assert url.startswith("rerun+http://127.0.0.1:")
        return cls()

    def get_state(self) -> object:
        FakeClient.polls += 1
        loaded = FakeClient.polls > 2
        return type("State", (), {"recordings": ["r"] if loaded else [], "loading": []})()

    def set_time(self, timeline: str, *, sequence: int, play_state: str) -> None:
        FakeClient.seeks.append((timeline, sequence, play_state))


def test_the_native_viewer_is_paused_at_the_frame_once_loaded(recording: Path) -> None:
    import time

    view.seek("rerun+http://127.0.0.1:9123/proxy", recording, 2, time.monotonic() + 10, FakeClient)
    assert FakeClient.polls == 3 and FakeClient.seeks == [("frame", 2, "paused")]


def test_view_at_an_event_and_at_a_frame(
    app: typer.Typer, recording: Path, launched: list[list[str]], monkeypatch: pytest.MonkeyPatch
) -> None:
    seeks: list[int] = []
    monkeypatch.setattr(view, "seek", lambda url, rec, frame, deadline, **_: seeks.append(frame))
    result = CliRunner().invoke(app, ["view", str(recording), "--event", "birth:2"])
    assert result.exit_code == 0, result.output
    births = view.open_recording(recording).events(["birth"])
    assert seeks == [births[1].frame] and f"birth at frame {births[1].frame}" in result.output
    assert launched[0][1:4] == ["--bind", "127.0.0.1", "--port"]
    result = CliRunner().invoke(app, ["view", str(recording), "--frame", "3"])
    assert result.exit_code == 0 and seeks[-1] == 3


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--frame", "99"], "--frame 99: not in"),
        (["--event", "1"], "--event 1: "),
        (["--event", "birth:0"], "expected K or KIND:K"),
        (["--frame", "1", "--event", "1"], "give one"),
    ],
)
def test_frames_and_events_the_recording_lacks_are_one_line(
    app: typer.Typer, recording: Path, launched: list[list[str]], flags: list[str], message: str
) -> None:
    result = CliRunner().invoke(app, ["view", str(recording), *flags])
    assert isinstance(result.exception, InputError)
    assert message in str(result.exception) and "\n" not in str(result.exception)
    assert launched == []


def test_a_headless_viewer_without_a_renderer_is_one_line(recording: Path, tmp_path: Path) -> None:
    """Without a Vulkan driver the headless viewer panics as it starts: --screenshot says so in one line
    (its backtrace stays in the viewer's log), exit code 2, no picture, no temporary folder left."""
    target = tmp_path / "shot.png"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    environment = {**os.environ, "VK_ICD_FILENAMES": str(tmp_path / "no-driver.json"), "TMPDIR": str(scratch)}
    command = [sys.executable, "-m", "grasp_viewer", "view", str(recording), "--screenshot", str(target)]
    result = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("grasp-viewer: error: --screenshot: "), result.stderr
    assert "mesa-vulkan-drivers" in lines[0]
    assert not target.exists() and list(scratch.iterdir()) == []


@pytest.mark.slow
@pytest.mark.skipif(not HAS_VULKAN, reason="no Vulkan driver (apt-get install mesa-vulkan-drivers)")
def test_a_screenshot_of_the_headless_viewer_at_a_frame(recording: Path, tmp_path: Path) -> None:
    """The headless viewer opens the recording, is paused at the frame and saves a 1920x1080 PNG; its
    server listens on 127.0.0.1 only."""
    target = tmp_path / "shot.png"
    command = [sys.executable, "-m", "grasp_viewer", "view", str(recording), "--frame", "2"]
    process = subprocess.Popen([*command, "--screenshot", str(target)], stdout=subprocess.PIPE, text=True)
    try:
        listening: set[tuple[str, int]] = set()
        while process.poll() is None and not target.exists():
            listening |= listening_sockets(descendants(process.pid))
            time.sleep(0.2)
        assert process.wait(timeout=120) == 0
    finally:
        if process.poll() is None:
            process.kill()
    assert Image.open(target).size == (1920, 1080)
    assert listening, "the headless viewer's server was never seen listening"
    assert {address for address, _ in listening} == {"127.0.0.1"}
