"""`grasp-viewer view`: the viewer command line, and bad recordings refused before any viewer starts."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from grasp_viewer.commands import view
from grasp_viewer.recording import RecordingWriter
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

    def fake_run(command: list[str], check: bool) -> subprocess.CompletedProcess:
        calls.append(command)
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(view.subprocess, "run", fake_run)
    return calls


def test_the_bundled_viewer_binary_exists() -> None:
    binary = view.rerun_binary()
    assert binary.is_file() and binary.name == "rerun"
    version = subprocess.run([str(binary), "--version"], capture_output=True, text=True, check=True)
    assert "0.41.0" in version.stdout


def test_native_and_web_command_lines(recording: Path) -> None:
    native = view.viewer_command(recording, web=False, web_port=9090, memory_limit=None)
    assert native[1:] == [str(recording)]
    web = view.viewer_command(recording, web=True, web_port=9191, memory_limit="2GB")
    assert web[1:] == [
        "--web-viewer",
        "--bind",
        "127.0.0.1",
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
