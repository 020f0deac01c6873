"""`grasp-viewer diff SEQ`, `grasp-viewer diff SPLIT_DIR` and `grasp-viewer diff A.rrd B.rrd`: the ID
switches one run makes and the other does not, and why (triage.service gets the runs, triage.compare
compares them, report.console prints and report.diff_report writes the HTML; studies.split_diff runs a
split's sequences and studies.split_report writes their index)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.flags.options import ServePort, expand_options
from grasp_viewer.recording.layout import recording_file
from grasp_viewer.report.console import print_diff
from grasp_viewer.report.diff_report import write_report
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.inputs import run_inputs
from grasp_viewer.run.service import DEFAULT_OUT, record_mode
from grasp_viewer.studies.backends import check_backend
from grasp_viewer.studies.split_diff import diff_split, is_split, split_outputs, split_tasks
from grasp_viewer.studies.split_report import print_index, write_index
from grasp_viewer.support.consoles import make_console
from grasp_viewer.support.interrupts import INTERRUPTED
from grasp_viewer.support.output_files import write_text
from grasp_viewer.triage.runs import parse_runs
from grasp_viewer.triage.service import (
    ComparedRuns,
    diff_recordings,
    diff_sequence,
    one_sequence,
    output_stem,
)
from grasp_viewer.viewer.ports import DEFAULT_REPORT_PORT, chosen_port
from grasp_viewer.viewer.serve import serve_report
from tracker.errors import InputError
from tracker.io.outputs import check_apart, reserve_outputs


# --- the command --------------------------------------------------------------------------------------
def diff_command(
    targets: Annotated[
        list[str] | None,
        typer.Argument(
            help="A sequence (scenario name, MOT folder or video, as for `run`) to track twice, a split "
            "folder of MOT sequences (each tracked twice, one index report), or two recordings A.rrd "
            "B.rrd to compare. Default: demo.",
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
    runs_text: Annotated[
        str | None,
        typer.Option(
            "--runs",
            help="The runs to compare, two or three, comma-separated: each a cue (iou2d, mask_iou, voxel) "
            "with any TrackerConfig changes of its own, CUE[:FIELD=VALUE]..., on the tracker flags' config "
            "(e.g. iou2d,mask_iou,voxel or voxel,voxel:voxel_size=0.05). (default: iou2d,voxel)",
            show_default=False,
        ),
    ] = None,
    record: Annotated[
        str,
        typer.Option(
            "--record",
            help="Side-by-side recording: `compact` (with images, which the report shows, sized for the "
            "viewer as `run --record compact`), `full` (every mask pixel and cloud point), `light` or "
            "`off`.",
        ),
    ] = "compact",
    json_path: Annotated[
        Path | None,
        typer.Option("--json", help="Also write the comparison as JSON to this file.", show_default=False),
    ] = None,
    wide: Annotated[
        bool,
        typer.Option(
            "--wide",
            help="Print causes and counterfactual verdicts in full, in lines as long as they need (for a "
            "wide terminal or a file); by default they are codes with a legend, so every table fits 80 "
            "columns.",
        ),
    ] = False,
    report_path: Annotated[
        Path | None,
        typer.Option(
            "--report",
            help="HTML failure report. Default: <out>/<SEQ>__diff.html (for two recordings: "
            "<A>__vs__<B>.html; for a split, its index: <out>/<SPLIT>__diff-index.html, each sequence's "
            "report <out>/<SEQ>__diff.html).",
            show_default=False,
        ),
    ] = None,
    serve: Annotated[
        bool,
        typer.Option(
            "--serve",
            help="Then serve the report and the web viewer on 127.0.0.1 (until Ctrl-C): each event row "
            "opens its recording at the event's frame.",
        ),
    ] = False,
    serve_port: ServePort = None,
    backend: Annotated[
        str,
        typer.Option(
            "--backend",
            help="For a split folder, where its sequences run, one task each: `process` (a local process "
            "pool) or `ray` (Ray, as for `ablate`; a cluster's nodes need the split, the output folder and "
            "the perception cache on a shared filesystem).",
        ),
    ] = "process",
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            min=1,
            help="For a split folder, sequences diffed at once: pool processes, or CPUs of the local Ray "
            "(1 = one after another in this process). (default: the number of CPUs)",
            show_default=False,
        ),
    ] = None,
    address: Annotated[
        str | None,
        typer.Option(
            "--address",
            help="For a split folder with --backend ray, the Ray cluster's address (e.g. ray://head:10001 "
            "or auto). (default: start a local Ray, shut it down afterwards)",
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
    if serve:  # a port that is taken fails now, not after the runs
        chosen_port("--serve-port", serve_port, DEFAULT_REPORT_PORT)
    # A partial recording (X.rrd.<pid>-<token>.partial, left by a killed run) is a recording too.
    recordings = [t for t in given if recording_file(t).suffix.lower() == ".rrd"]
    if recordings:
        if len(given) != 2 or len(recordings) != 2:
            raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
        if tracker.variant or tracker.preset_name != "grasptrack" or runs_text is not None:
            raise InputError(
                "tracker flags and --runs apply to `diff SEQ`; two recordings are compared as recorded"
            )
        first, second = Path(given[0]), Path(given[1])
        folder = out if out is not None else first.parent
        report = (
            report_path or folder / f"{recording_file(first).stem}__vs__{recording_file(second).stem}.html"
        )
        check_apart(
            {"--report": report, "--json": json_path},
            {first: "a compared recording", second: "a compared recording"},
        )
        with reserve_outputs(report, json_path):
            write_outputs(diff_recordings(first, second), report, json_path, wide=wide)
        if serve:
            serve_report(report, serve_port)
        return
    if len(given) != 1:
        raise InputError("diff takes one sequence or two recordings (A.rrd B.rrd)")
    if "association" in tracker.changes:
        raise InputError("diff sets each run's association itself (--runs); leave out --association")
    runs = parse_runs(runs_text, tracker)
    mode = record_mode(record)
    folder = out if out is not None else DEFAULT_OUT
    runs_on = check_backend(backend, address)
    if is_split(given[0]):
        if serve:
            raise InputError(
                "--serve serves one sequence's report: diff the split, then `grasp-viewer report "
                "<out>/<SEQ>__diff.html --serve`"
            )
        split = Path(given[0]).resolve().name
        index = report_path or folder / f"{split}__diff-index.html"
        tasks = split_tasks(
            given[0],
            tracker,
            runs,
            perception,
            folder=folder,
            mode=mode,
            options=options,
            index={"--report": index, "--json": json_path},
        )
        # Every sequence's outputs and the index, checked and claimed before the first run.
        with reserve_outputs(*split_outputs(tasks, (index, json_path))):
            result = diff_split(
                tasks, split, backend=runs_on, workers=workers, address=address, progress=options.progress
            )
            print_index(result, make_console())
            write_index(index, result)
            if json_path is not None:
                write_text(json_path, json.dumps(result.to_json(), indent=1))
        make_console().print(f"  index     {index}", markup=False)
        if json_path is not None:
            make_console().print(f"  json      {json_path}", markup=False)
        if result.interrupted:
            make_console(stderr=True).print(
                f"[yellow]interrupted: {len(result.finished)} of {len(tasks)} sequences compared; "
                "the index lists them[/yellow]"
            )
            raise typer.Exit(INTERRUPTED)
        if result.failed:
            for failure in result.failed:
                print(
                    f"grasp-viewer: error: {failure.name}: {' '.join(failure.reason.split())}",
                    file=sys.stderr,
                )
            # Bad input is 2, as for one sequence; a failure that is not (a bug) is 1.
            raise typer.Exit(2 if all(f.input_error for f in result.failed) else 1)
        return
    sequence = one_sequence(given[0], options)
    stem = output_stem(sequence, tracker, perception, options.frames, runs)
    recording = folder / f"{stem}.rrd"
    report = report_path or folder / f"{stem}.html"
    check_apart(
        {"the recording": None if mode is None else recording, "--report": report, "--json": json_path},
        run_inputs(sequence, perception),
    )
    # Checked and claimed before the two runs: a folder in the way fails now, not after them.
    with reserve_outputs(None if mode is None else recording, report, json_path):
        compared = diff_sequence(
            sequence, runs, perception, recording_path=recording, mode=mode, options=options
        )
        if compared is None:
            make_console(stderr=True).print("[yellow]interrupted: nothing compared, nothing written[/yellow]")
            raise typer.Exit(INTERRUPTED)
        write_outputs(compared, report, json_path, wide=wide)
    if serve:
        serve_report(report, serve_port)


WIDE_COLUMNS = 250
"""Line length of `diff --wide`: enough for every cause and verdict in full."""


def write_outputs(
    compared: ComparedRuns, report: Path, json_path: Path | None, *, wide: bool = False
) -> None:
    """Print the comparison, write its report (and JSON), and say where everything went."""
    console = make_console()
    if wide:
        console = make_console(width=max(console.width, WIDE_COLUMNS))
    print_diff(compared.report, console, wide=wide)
    write_report(report, compared.report, compared.frames, compared.no_images, compared.linked_recordings)
    if json_path is not None:
        write_text(json_path, json.dumps(compared.report.to_json(), indent=1))
    if compared.recording is not None:
        console.print(f"  recording {compared.recording}", markup=False)
    console.print(f"  report    {report}", markup=False)
    if json_path is not None:
        console.print(f"  json      {json_path}", markup=False)


def register(app: typer.Typer) -> None:
    app.command("diff")(expand_options(diff_command))
