"""A disk that fills up while `run` and `diff` record (issue 25, item 6), on a real 4 MiB tmpfs: one line
naming the recording, exit code 2, nothing left half-written (Rerun's own "File-writer thread shut down
prematurely" used to end it in a traceback). Mounting needs root; elsewhere the test skips and says so."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    mount = tmp_path / "disk"
    mount.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)], capture_output=True, check=False
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {mounted.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=False)


@pytest.mark.parametrize("command", ["run", "diff"])
def test_a_full_disk_while_recording_is_one_line(small_disk: Path, tmp_path: Path, command: str) -> None:
    out = small_disk / "out"
    environment = {**os.environ, "GRASP_CACHE_DIR": str(tmp_path / "cache")}  # the cache has room
    arguments = [sys.executable, "-m", "grasp_viewer", command, "demo", "--out", str(out), "--no-progress"]
    result = subprocess.run(arguments, capture_output=True, text=True, env=environment, timeout=180)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"grasp-viewer: error: {out}/"), lines[0]  # the recording it was writing
    assert "Rerun could not write the recording" in lines[0] and "left on its disk" in lines[0]
    left = sorted(p.name for p in out.rglob("*")) if out.exists() else []
    assert not [name for name in left if not name.endswith(".lock")], left
