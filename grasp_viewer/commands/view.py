"""`grasp-viewer view REC.rrd [--web]`: open a recording in the Rerun viewer bundled with rerun-sdk.

The recording is checked first through the reader (a missing, corrupt or foreign file is one line and
exit code 2, before any window opens); then the `rerun` binary that ships with the pinned rerun-sdk
runs it, natively or as a web viewer served on 127.0.0.1 only. The recording's embedded blueprint
lays the viewer out.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.reader import open_recording
from tracker.errors import InputError

LOCALHOST = "127.0.0.1"


def rerun_binary() -> Path:
    """The viewer executable of the installed rerun-sdk (the `rerun_cli` package), else `rerun` on PATH."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        bundled = Path(spec.origin).parent / "rerun"
        if bundled.is_file():
            return bundled
    found = shutil.which("rerun")
    if found is None:
        raise InputError("the Rerun viewer is not installed (no rerun_cli package, no `rerun` on PATH)")
    return Path(found)


def viewer_command(recording: Path, web: bool, web_port: int, memory_limit: str | None) -> list[str]:
    """The command line that opens `recording` (exposed for tests)."""
    command = [str(rerun_binary())]
    if web:
        command += ["--web-viewer", "--bind", LOCALHOST, "--web-viewer-port", str(web_port)]
    if memory_limit is not None:
        command += ["--memory-limit", memory_limit]
    return [*command, str(recording)]


def view_command(
    recording: Annotated[Path, typer.Argument(help="The .rrd recording to open.", show_default=False)],
    web: Annotated[
        bool,
        typer.Option(
            "--web",
            help="Serve the web viewer on 127.0.0.1 and open it in a browser. Default: the native viewer.",
            show_default=False,
        ),
    ] = False,
    web_port: Annotated[
        int, typer.Option("--web-port", help="HTTP port of the web viewer (0 picks a free one).")
    ] = 9090,
    memory_limit: Annotated[
        str | None,
        typer.Option(
            "--memory-limit",
            help="Viewer memory cap, e.g. 4GB or 50%; past it the oldest data is dropped. "
            "Default: Rerun's, 75% of RAM.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Open a recording in the Rerun viewer (native window, or --web for a browser)."""
    opened = open_recording(recording)
    if opened.notice is not None:
        print(f"grasp-viewer: note: {opened.notice}", file=sys.stderr)
    command = viewer_command(recording, web, web_port, memory_limit)
    if web:
        print(f"grasp-viewer: serving the web viewer on http://{LOCALHOST}:{web_port} (Ctrl-C stops it)")
    try:
        completed = subprocess.run(command, check=False)
    except KeyboardInterrupt:
        return
    if completed.returncode != 0:
        raise typer.Exit(completed.returncode)


def register(app: typer.Typer) -> None:
    app.command("view")(view_command)
