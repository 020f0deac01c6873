"""Rerun's settings folders, the user's and the test session's own.

Rerun (SDK and CLI) keeps its settings in $XDG_CONFIG_HOME/rerun (default ~/.config/rerun) and its
analytics queue in $XDG_DATA_HOME/rerun (default ~/.local/share/rerun); the CLI writes there even with
RERUN_ANALYTICS=0. `isolate()` points both variables at a temporary folder for this process and its
children, and remembers where the user's folders are, so a test can check they come out untouched.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

_DEFAULTS = {"XDG_CONFIG_HOME": Path.home() / ".config", "XDG_DATA_HOME": Path.home() / ".local" / "share"}

USER_DIRS: tuple[Path, ...] = ()
"""The user's Rerun folders, as they were before isolate()."""
SESSION_DIRS: tuple[Path, ...] = ()
"""Where Rerun keeps its settings during the test session."""


def isolate() -> None:
    global USER_DIRS, SESSION_DIRS
    home = Path(tempfile.mkdtemp(prefix="grasp-tests-rerun-"))
    user, session = [], []
    for variable, default in _DEFAULTS.items():
        user.append(Path(os.environ.get(variable) or default) / "rerun")
        os.environ[variable] = str(home / variable.lower())
        session.append(home / variable.lower() / "rerun")
    USER_DIRS, SESSION_DIRS = tuple(user), tuple(session)


def snapshot(folders: tuple[Path, ...]) -> dict[str, tuple[int, int, bytes]]:
    """Every file below the folders: (size, mtime in ns, content)."""
    return {
        str(path): (path.stat().st_size, path.stat().st_mtime_ns, path.read_bytes())
        for folder in folders
        if folder.is_dir()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }
