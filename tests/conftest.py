"""Test session set-up: Rerun kept away from the user's settings, and the `shared` marker's skip.

Rerun's SDK and CLI (the tests run `rerun rrd verify`) keep settings and an analytics queue in the user's
folders; the session switches analytics off through the environment (RERUN_ANALYTICS=0) and points
Rerun at folders of its own (tests/helpers/rerun_home.py), so a test run never changes what the user has
set up. test_session.py checks that.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.helpers import rerun_home
from tests.helpers.shared_data import SHARED_DATA

os.environ["RERUN_ANALYTICS"] = "0"
# pytest-xdist gives its workers COLUMNS=80; a test that means a width sets one (monkeypatch), and the
# commands off a terminal without COLUMNS print unwrapped lines, which the tests read.
os.environ.pop("COLUMNS", None)
rerun_home.isolate()
# Torch's OpenMP threads spin while waiting unless told not to; on 2 shared cores that slows everything.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


CLI_TESTS = Path(__file__).resolve().parent / "cli"
"""End-to-end tests of the command line: each is marked `cli` (`-m "not cli"` leaves them out)."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """`@pytest.mark.shared(*parts)`: skip unless SHARED_DATA/<parts> exists (a fresh clone has no
    ../shared); `-m "not shared"` deselects these tests. Tests under tests/cli/ get the `cli` marker."""
    for item in items:
        if item.path.is_relative_to(CLI_TESTS):
            item.add_marker(pytest.mark.cli)
        missing = [
            p for p in (SHARED_DATA.joinpath(*m.args) for m in item.iter_markers("shared")) if not p.exists()
        ]
        if missing:
            item.add_marker(
                pytest.mark.skip(reason=f"needs {missing[0]} (shared MOT data is not in a fresh clone)")
            )
