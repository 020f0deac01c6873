"""Run the `grasp-viewer` entry point in-process, as a user would from a shell."""

from __future__ import annotations

import pytest

from grasp_viewer.cli import main


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `grasp-viewer ARGS`."""
    code = 0
    try:
        main([str(a) for a in args])
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line_error(code: int, err: str) -> str:
    """The one line a refused command prints (exit code 2), without its `grasp-viewer: error: `."""
    assert code == 2, err
    (line,) = err.splitlines()
    assert line.startswith("grasp-viewer: error: "), line
    return line.removeprefix("grasp-viewer: error: ")
