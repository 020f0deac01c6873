"""The commands' consoles decide their width when they print, not when they are made (at import)."""

from __future__ import annotations

import io
import sys

import pytest

from grasp_viewer.support.consoles import OFF_TERMINAL_WIDTH, make_console


def printed(console, text: str, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    console.print(text, markup=False, highlight=False)
    return stream.getvalue().splitlines()


def test_a_console_made_while_columns_was_set_does_not_keep_that_width(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    console = make_console(stderr=True)
    monkeypatch.delenv("COLUMNS")
    assert console.width == OFF_TERMINAL_WIDTH
    assert printed(console, "x" * 150, monkeypatch) == ["x" * 150]  # off a terminal: not wrapped
    monkeypatch.setenv("COLUMNS", "40")
    assert printed(console, "y" * 100, monkeypatch) == ["y" * 40, "y" * 40, "y" * 20]


def test_an_explicit_width_stays(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    console = make_console(stderr=True, width=50)
    monkeypatch.setenv("COLUMNS", "200")
    assert console.width == 50
