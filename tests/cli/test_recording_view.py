"""`grasp-viewer view`: the viewer command line, opening at a frame or an event, and bad recordings and
flags refused before any viewer starts."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import ClassVar

import pytest
import typer
from typer.testing import CliRunner

from grasp_viewer.commands import view
from grasp_viewer.recording.writer import RecordingWriter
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
        def __init__(self, command: list[str]) -> None:
            calls.append(command)

        def wait(self) -> int:
            return 0

    monkeypatch.setattr(view.subprocess, "Popen", FakeViewer)
    return calls


def test_the_bundled_viewer_binary_exists() -> None:
    binary = view.rerun_binary()
    assert binary.is_file() and binary.name == "rerun"
    version = subprocess.run([str(binary), "--version"], capture_output=True, text=True, check=True)
    assert "0.41.0" in version.stdout


def test_native_and_web_command_lines(recording: Path) -> None:
    native = view.viewer_command(recording, web=False, web_port=9090, memory_limit=None)
    assert native[1:] == ["--bind", "127.0.0.1", str(recording)]
    at_frame = view.viewer_command(recording, web=False, web_port=9090, memory_limit=None, control_port=9123)
    assert at_frame[1:] == ["--bind", "127.0.0.1", "--port", "9123", str(recording)]
    web = view.viewer_command(recording, web=True, web_port=9191, memory_limit="2GB")
    assert web[1:] == [
        "--bind",
        "127.0.0.1",
        "--web-viewer",
        "--web-viewer-port",
        "9191",
        "--memory-limit",
        "2GB",
        str(recording),
    ]


def test_view_opens_a_good_recording(app: typer.Typer, recording: Path, launched: list[list[str]]) -> None:
    result = CliRunner().invoke(app, ["view", str(recording), "--web"])
    assert result.exit_code == 0, result.output
    assert launched == [view.viewer_command(recording, web=True, web_port=9090, memory_limit=None)]
    assert "http://127.0.0.1:9090" in result.output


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
    assert "--web-port" in help_text and "9090" in help_text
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
    monkeypatch.setattr(view, "seek", lambda url, rec, frame, deadline: seeks.append(frame))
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


def test_a_headless_viewer_that_cannot_start_is_one_line(
    app: typer.Typer, recording: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Without a Vulkan or OpenGL driver the headless viewer exits at once; --screenshot says so."""
    from rerun.experimental import ViewerClient

    def no_renderer(**_: object) -> None:
        raise ConnectionError("transport error")

    monkeypatch.setattr(ViewerClient, "spawn", no_renderer)
    target = tmp_path / "shot.png"
    result = CliRunner().invoke(app, ["view", str(recording), "--screenshot", str(target)])
    assert isinstance(result.exception, InputError)
    assert "headless Rerun viewer did not start" in str(result.exception)
    assert "\n" not in str(result.exception) and not target.exists()
