"""Recordings written by another Rerun release, migrated for the installed viewer when it opens them.

Rerun's viewer promises to read the files of the release before its own only (rerun-notes §8), so a
recording whose writer's rerun-sdk release (its `versions` property) is not the installed one is
opened through a copy migrated with `rerun rrd migrate`, in the command's temporary folder; the user's
file is never changed. The reader (recording.reader) reads such files as they are; its tests keep
recordings written by rerun-sdk 0.41 to hold it to that.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import rerun as rr

from grasp_viewer.recording.reader import open_recording
from grasp_viewer.viewer.rerun_processes import RerunProcesses, last_words
from tracker.errors import InputError


def release(version: str) -> tuple[str, ...]:
    """A version's release, major and minor ("0.41.0" -> ("0", "41"))."""
    return tuple(version.split(".")[:2])


def needs_migration(path: Path) -> str | None:
    """The rerun-sdk version that wrote the recording when it is not the installed release, else None."""
    written = str(open_recording(path).properties.versions.get("rerun_sdk", ""))
    return None if release(written) == release(rr.__version__) else written


def for_this_viewer(path: Path, processes: RerunProcesses) -> Path:
    """The file to give the installed viewer: `path`, or a migrated copy of it (module docstring)."""
    written = needs_migration(path)
    if written is None:
        return path
    copy = Path(tempfile.mkdtemp(prefix="migrated-", dir=processes.folder)) / path.name
    shutil.copyfile(path, copy)
    result = processes.run(["rrd", "migrate", str(copy)])
    if result.returncode != 0:
        raise InputError(
            f"{path}: written by rerun-sdk {written}, and `rerun rrd migrate` could not bring a copy to "
            f"{rr.__version__} ({last_words(result.stdout)})"
        )
    copy.with_name(f"{copy.stem}.backup.rrd").unlink(missing_ok=True)
    return copy
