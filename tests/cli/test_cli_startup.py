"""A command registers alone, so that it imports only what it runs on: `run` must not pay for the viewer's
modules (rerun, pandas) or for scipy.optimize (the metrics import it on first use), and its help and
errors are the same as with every command registered."""

from __future__ import annotations

import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from grasp_viewer.cli import COMMANDS, build_app, commands_for

HEAVY = (
    "rerun",
    "pandas",
    "scipy.optimize",
    "scipy.sparse",
    "scipy.spatial",
    "numba",
    "torch",
    "onnxruntime",
)


def test_the_first_argument_picks_the_command_and_anything_else_gets_all() -> None:
    assert commands_for(["run", "demo"]) == ("run",)
    assert commands_for(["diff", "--help"]) == ("diff",)
    for args in ([], ["--help"], ["bogus"], ["demo", "run"]):
        assert tuple(commands_for(args)) == COMMANDS


def test_run_alone_imports_none_of_the_heavy_libraries() -> None:
    script = (
        "import sys\n"
        "from grasp_viewer.cli import build_app\n"
        "build_app(('run',))\n"
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    loaded = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert loaded.stdout.split() == []


@pytest.mark.parametrize("name", COMMANDS)
def test_a_command_alone_has_the_help_it_has_among_all(name: str) -> None:
    def help_of(app: typer.Typer) -> str:
        result = CliRunner().invoke(app, [name, "--help"], terminal_width=100)
        assert result.exit_code == 0, result.output
        return result.output

    alone = help_of(build_app((name,)))
    assert alone == help_of(build_app(COMMANDS))
    assert f"grasp-viewer {name}" in alone  # a command of the group, not the program itself
