"""`grasp-viewer models`: lists every adapter's weights, where they were looked for, and how to get them."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from grasp_viewer.commands import models


def models_app() -> typer.Typer:
    app = typer.Typer()

    @app.callback()
    def root() -> None:
        """Keeps `models` a named subcommand, as in the real CLI."""

    models.register(app)
    return app


def test_models_lists_found_and_missing_weights(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GRASP_MODELS_DIR", "")  # recorded, so the command's own setting is undone
    monkeypatch.setenv("GRASP_SHARED", str(tmp_path / "no-shared"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setattr(
        models,
        "ADAPTER_MODULES",
        ("tracker.perception.yolox", "tracker.perception.reid", "tracker.perception.no_such_adapter"),
    )
    weights = tmp_path / "mine" / "detector" / "yolox_nano_416x416.onnx"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"not checked here")
    result = CliRunner().invoke(
        models_app(), ["models", "--models-dir", str(tmp_path / "mine")], env={"COLUMNS": "600"}
    )
    assert result.exit_code == 0, result.output
    out = result.output
    assert str(weights) in out  # found
    assert "no_such_adapter" in out and "adapter not installed" in out
    assert "missing" in out and "osnet_x0_25_msmt17.onnx" in out
    # The missing weights come with a command to get them, on one line.
    assert "releases/download/0.1.1rc0/yolox_nano.onnx" not in out  # the nano was found
    assert any(line.startswith("pip install torch torchreid") for line in out.splitlines())


def test_shared_models_folder_is_searched_after_the_given_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shared = tmp_path / "shared"
    (shared / "data" / "models").mkdir(parents=True)
    monkeypatch.setenv("GRASP_SHARED", str(shared))
    monkeypatch.setenv("GRASP_MODELS_DIR", str(tmp_path / "env"))
    models.configure_model_dirs([tmp_path / "flag"])
    from tracker.perception.onnx_models import model_search_dirs

    dirs = model_search_dirs()
    assert dirs[:3] == [tmp_path / "flag", tmp_path / "env", shared / "data" / "models"]
    assert dirs[3].name == "models" and dirs[3].parent.name == "grasp-viewer"
