"""`grasp-viewer diff SEQ` and `grasp-viewer diff A.rrd B.rrd`: the ID switches one run makes and the other
does not, and why (grasp_viewer.diff_runs gets the runs, grasp_viewer.diff compares them, diff_console
prints and report writes the HTML)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from grasp_viewer.diff_console import print_diff
from grasp_viewer.diff_runs import ComparedRuns, diff_recordings, diff_sequence, one_sequence, output_stem
from grasp_viewer.interrupts import INTERRUPTED
from grasp_viewer.options import RunOptions, expand_options
from grasp_viewer.output_files import write_text
from grasp_viewer.providers import PerceptionChoice
from grasp_viewer.recording import recording_file
from grasp_viewer.report import write_report
from grasp_viewer.runs import DEFAULT_OUT, record_mode
from grasp_viewer.tracker_flags import TrackerChoice
from tracker.errors import InputError
from tracker.io.outputs import reserve_outputs


# --- the command --------------------------------------------------------------------------------------
def diff_command(
    targets: Annotated[
        list[str] | None,
        typer.Argument(
            help="A sequence (scenario name, MOT folder or video, as for `run`) to track twice, or two "
            "recordings A.rrd B.rrd to compare. Default: demo.",
            show_default=False,
        ),
    ] = None,
    *,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Folder of the side-by-side recording and the report. Default: recordings/ (for two "
            "recordings: the first one's folder).",
            show_default=False,
        ),
    ] = None,
    record: Annotated[
        str,
        typer.Option(
            "--record",
            help="Side-by-side recording: `full` (with images, which the report shows), `light` or `off`.",
        ),
    ] = "full",
    json_path: Annotated[
        Path | None,
        typer.Option("--json", help="Also write the comparison as JSON to this file.", show_default=False),
    ] = None,
    report_path: Annotated[
        Path | None,
        typer.Option(
            "--report",
            help="HTML failure report. Default: <out>/<SEQ>__diff.html (for two recordings: "
            "<A>__vs__<B>.html).",
            show_default=False,
        ),
    ] = None,
    options: RunOptions,
    tracker: TrackerChoice,
    perception: PerceptionChoice,
) -> None:
    """Run 2D-IoU and voxel-IoU association on the same perception (or compare two recordings) and list
    the ID switches each makes that the other does not, with the cue values behind each decision."""
    given = targets or ["demo"]
    # A partial recording (X.rrd.<pid>-<token>.partial, left by a killed run) is a recording too.
    recordings = [t for t in given if recording_file(t).suffix.lower() == ".rrd"]
    if recordings:
        if len(given) != 2 or len(recordings) != 2:
            raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
        if tracker.variant or tracker.preset_name != "grasptrack":
            raise InputError("tracker flags apply to `diff SEQ`; two recordings are compared as recorded")
        first, second = Path(given[0]), Path(given[1])
        folder = out if out is not None else first.parent
        report = (
            report_path or folder / f"{recording_file(first).stem}__vs__{recording_file(second).stem}.html"
        )
        with reserve_outputs(report, json_path):
            write_outputs(diff_recordings(first, second), report, json_path)
        return
    if len(given) != 1:
        raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
    mode = record_mode(record)
    folder = out if out is not None else DEFAULT_OUT
    sequence = one_sequence(given[0], options)
    stem = output_stem(sequence.info.name, tracker)
    recording = folder / f"{stem}.rrd"
    report = report_path or folder / f"{stem}.html"
    # Checked and claimed before the two runs: a folder in the way fails now, not after them.
    with reserve_outputs(None if mode is None else recording, report, json_path):
        compared = diff_sequence(
            sequence, tracker, perception, recording_path=recording, mode=mode, options=options
        )
        if compared is None:
            Console(stderr=True).print("[yellow]interrupted: nothing compared, nothing written[/yellow]")
            raise typer.Exit(INTERRUPTED)
        write_outputs(compared, report, json_path)


def write_outputs(compared: ComparedRuns, report: Path, json_path: Path | None) -> None:
    """Print the comparison, write its report (and JSON), and say where everything went."""
    console = Console()
    print_diff(compared.report, console)
    write_report(report, compared.report, compared.frames, compared.no_images)
    if json_path is not None:
        write_text(json_path, json.dumps(compared.report.to_json(), indent=1))
    if compared.recording is not None:
        console.print(f"  recording {compared.recording}", markup=False)
    console.print(f"  report    {report}", markup=False)
    if json_path is not None:
        console.print(f"  json      {json_path}", markup=False)


def register(app: typer.Typer) -> None:
    app.command("diff")(expand_options(diff_command))
