"""`grasp-viewer report REPORT.html --serve`: serve a report written by `diff` with the web viewer beside
it, on 127.0.0.1 only (grasp_viewer.viewer.serve): each event row opens its recording at the event's frame.
Ctrl-C ends it with exit code 130, SIGTERM with 143, SIGHUP with 129; no server outlives it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.flags.options import ServePort
from grasp_viewer.viewer.serve import serve_report
from tracker.errors import InputError


def report_command(
    report: Annotated[
        Path, typer.Argument(help="An HTML report written by `grasp-viewer diff`.", show_default=False)
    ],
    serve: Annotated[
        bool,
        typer.Option("--serve", help="Serve it and the web viewer on 127.0.0.1 until Ctrl-C (required)."),
    ] = False,
    serve_port: ServePort = None,
) -> None:
    """Serve a diff report with the web viewer, so that its links open the recordings at the switches."""
    if not serve:
        raise InputError("report: nothing to do without --serve (the report itself is a file to open)")
    serve_report(report, serve_port)


def register(app: typer.Typer) -> None:
    app.command("report")(report_command)
