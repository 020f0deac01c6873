"""`grasp-viewer view REC.rrd [--frame N | --event K] [--web] [--screenshot FILE]`: open a recording in
the Rerun viewer bundled with rerun-sdk, with the time cursor at a frame or an event when asked.

The recording is checked first through the reader (a missing, corrupt or foreign file, a frame it does not
hold, an event it does not have: one line and exit code 2, before any window opens), and so are the
ports (one that is taken or not a port: one line, before anything says it is serving). Everything binds
127.0.0.1 only, on free ports unless one is asked for. The native viewer is the `rerun` binary, with the
user's own Rerun settings; a frame is reached through its control API once the file has loaded. The web
viewer (its page with analytics off) opens the file as it is, or, at a frame, through a local catalog
server (grasp_viewer.viewer.serve; see viewer.links for why). --screenshot runs the native viewer
headless, saves a PNG of it at the frame and quits. A recording written by another Rerun release is
opened through a migrated copy (viewer.migration). No Rerun process outlives the command: Ctrl-C
(exit 130), SIGTERM (143) and SIGHUP (129) stop them and remove their temporary folder
(viewer.rerun_processes, viewer.stop_signals).
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
import webbrowser
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_viewer.recording.layout import TIMELINE
from grasp_viewer.recording.reader import open_recording
from grasp_viewer.viewer.links import check_frame, event_frame, rerun_binary, web_viewer_url
from grasp_viewer.viewer.migration import for_this_viewer, needs_migration
from grasp_viewer.viewer.ports import LOCALHOST, MAX_PORT, answers, chosen_port, free_port
from grasp_viewer.viewer.rerun_processes import RerunProcesses, die_with_parent, rerun_processes
from grasp_viewer.viewer.serve import ViewerServices
from grasp_viewer.viewer.stop_signals import stop_signals_raised
from tracker.errors import InputError, first_line
from tracker.io.outputs import check_apart

CONTROL_SECONDS = 60.0
"""How long the native viewer may take to start and load the recording before its time is set."""
SETTLE_SECONDS = 3.0
"""Rendering time given to a headless viewer after the seek, before the screenshot."""
DEFAULT_WEB_PORT = 9090
"""The web viewer's port when none is asked for (a free one when it is taken)."""
NO_RENDERER = (
    "it needs a Vulkan or OpenGL driver; on Debian: apt-get install mesa-vulkan-drivers, whose lavapipe "
    "is enough"
)


def viewer_command(recording: Path, memory_limit: str | None, control_port: int | None = None) -> list[str]:
    """The command line of the native viewer on `recording` (exposed for tests); control_port: its own
    server, through which the time cursor is set."""
    command = [str(rerun_binary()), "--bind", LOCALHOST]
    if control_port is not None:
        command += ["--port", str(control_port)]
    if memory_limit is not None:
        command += ["--memory-limit", memory_limit]
    return [*command, str(recording)]


def web_viewer_arguments(
    recording: Path, web_port: int, grpc_port: int, memory_limit: str | None
) -> list[str]:
    """The arguments of `rerun` serving the web viewer on `recording`: its page on web_port, the data
    through its gRPC relay on grpc_port (both 127.0.0.1)."""
    arguments = ["--serve-web", "--bind", LOCALHOST, "--web-viewer-port", str(web_port)]
    arguments += ["--port", str(grpc_port)]
    if memory_limit is not None:
        arguments += ["--memory-limit", memory_limit]
    return [*arguments, str(recording.resolve())]


def _viewer_client() -> Any:
    import rerun as rr

    return rr.Viewer


def seek(
    control_url: str,
    recording: Path,
    frame: int,
    deadline: float,
    client_type: type | None = None,
    check: Callable[[], None] | None = None,
) -> Any:
    """Connect to the viewer at control_url, wait until `recording` has loaded, pause it at `frame`.
    check: called before each try (raises when the viewer's process has stopped)."""
    client_class = client_type or _viewer_client()
    while True:
        if check is not None:
            check()
        try:
            client = client_class.connect(control_url)
            state = client.get_state()
            if state.recordings and not state.loading:
                client.set_time(TIMELINE, sequence=frame, play_state="paused")
                return client
        except (ConnectionError, RuntimeError, TimeoutError):
            pass
        if time.monotonic() > deadline:
            raise InputError(f"{recording}: the viewer did not load it within {CONTROL_SECONDS:.0f} s")
        time.sleep(0.3)


def screenshot(recording: Path, frame: int, target: Path) -> None:
    """A PNG of the headless native viewer (1920x1080) showing the recording at the frame."""
    with rerun_processes() as processes:
        port = free_port()
        processes.start("headless viewer", ["--headless", "--bind", LOCALHOST, "--port", str(port)])
        source = for_this_viewer(recording, processes)
        try:
            viewer = seek_started(processes, f"rerun+http://{LOCALHOST}:{port}/relay", source, frame)
            time.sleep(SETTLE_SECONDS)
            processes.check()
            viewer.save_screenshot(str(target.resolve()))
        except InputError as error:
            raise InputError(f"--screenshot: {error} ({NO_RENDERER})") from None
        except (ConnectionError, RuntimeError, TimeoutError) as error:
            # The viewer's own words when it has stopped (a panic without a renderer), else the SDK's.
            problem = processes.stopped() or f"the headless Rerun viewer failed: {first_line(error)}"
            raise InputError(f"--screenshot: {problem} ({NO_RENDERER})") from None


def seek_started(processes: RerunProcesses, url: str, recording: Path, frame: int) -> Any:
    """The viewer just started at `url`, with `recording` open and paused at `frame`; InputError when its
    process stops first."""
    deadline = time.monotonic() + CONTROL_SECONDS
    viewer_class = _viewer_client()
    while True:
        processes.check()
        try:
            viewer = viewer_class.connect(url)
            viewer.get_state()
            break
        except (ConnectionError, RuntimeError, TimeoutError):
            if time.monotonic() > deadline:
                raise InputError(
                    f"the headless Rerun viewer did not answer within {CONTROL_SECONDS:.0f} s"
                ) from None
            time.sleep(0.3)
    viewer.open(str(recording.resolve()))
    return seek(url, recording, frame, deadline, check=processes.check)


def view_command(
    recording: Annotated[Path, typer.Argument(help="The .rrd recording to open.", show_default=False)],
    frame: Annotated[
        int | None,
        typer.Option(
            "--frame",
            help="Open with the time cursor at this frame (the `frame` timeline).",
            show_default=False,
        ),
    ] = None,
    event: Annotated[
        str | None,
        typer.Option(
            "--event",
            help="Open at an event's frame: K = the K-th ID switch as `replay` numbers them, KIND:K = the "
            "K-th event of that kind (birth, death, lost, reupdated, recovered, id_switch).",
            show_default=False,
        ),
    ] = None,
    web: Annotated[
        bool,
        typer.Option(
            "--web",
            help="Serve the web viewer on 127.0.0.1 and open it in a browser. Default: the native viewer.",
            show_default=False,
        ),
    ] = False,
    web_port: Annotated[
        int | None,
        typer.Option(
            "--web-port",
            min=0,
            max=MAX_PORT,
            help=f"HTTP port of the web viewer: default {DEFAULT_WEB_PORT}, or a free one when it is taken; "
            "0 picks a free one.",
            show_default=False,
        ),
    ] = None,
    memory_limit: Annotated[
        str | None,
        typer.Option(
            "--memory-limit",
            help="Viewer memory cap, e.g. 4GB or 50%; past it the oldest data is dropped. "
            "Default: Rerun's, 75% of RAM.",
            show_default=False,
        ),
    ] = None,
    screenshot_to: Annotated[
        Path | None,
        typer.Option(
            "--screenshot",
            help="Save a PNG of the viewer (run headless, 1920x1080) at the frame to this file and quit. "
            "Needs a Vulkan driver (lavapipe is enough).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Open a recording in the Rerun viewer (native window, or --web for a browser), at a frame or event."""
    check_apart({"--screenshot": screenshot_to}, {recording: "the recording"})
    opened = open_recording(recording)
    if opened.notice is not None:
        print(f"grasp-viewer: note: {opened.notice}", file=sys.stderr)
    if frame is not None and event is not None:
        raise InputError("--frame and --event name the same thing: give one")
    if event is not None:
        frame, chosen = event_frame(opened, event)
        print(f"grasp-viewer: event {event}: {chosen.kind} at frame {frame}")
    elif frame is not None:
        check_frame(opened, frame)
    if screenshot_to is not None:
        screenshot(recording, frame if frame is not None else int(opened.frames[0]), screenshot_to)
        print(f"grasp-viewer: screenshot {screenshot_to}")
        return
    if web:
        port = chosen_port("--web-port", web_port, DEFAULT_WEB_PORT)
        with stop_signals_raised():
            if frame is not None:
                serve_at_frame(recording, frame, port)
            else:
                serve_web(recording, port, memory_limit)
        return
    with stop_signals_raised(), contextlib.ExitStack() as stack:
        source = recording
        if needs_migration(recording):
            source = for_this_viewer(recording, stack.enter_context(rerun_processes()))
        code = open_native(source, frame, memory_limit)
    if code != 0:
        raise typer.Exit(code)


def open_native(recording: Path, frame: int | None, memory_limit: str | None) -> int:
    """The native viewer on the recording, paused at the frame when given, until its window closes; its
    exit code. Stopped with the command (Ctrl-C, SIGTERM, SIGHUP)."""
    control = None if frame is None else free_port()
    process = subprocess.Popen(viewer_command(recording, memory_limit, control), preexec_fn=die_with_parent)
    try:
        if control is not None and frame is not None:
            url = f"rerun+http://{LOCALHOST}:{control}/relay"
            seek(url, recording, frame, time.monotonic() + CONTROL_SECONDS)
        return process.wait()
    finally:
        if process.poll() is None:
            process.terminate()
            process.wait()


def serve_web(recording: Path, port: int, memory_limit: str | None) -> None:
    """The web viewer on the recording (from its start) on 127.0.0.1:port, until Ctrl-C."""
    with rerun_processes() as processes:
        grpc = free_port()
        source = for_this_viewer(recording, processes)
        process = processes.start("web viewer", web_viewer_arguments(source, port, grpc, memory_limit))
        deadline = time.monotonic() + CONTROL_SECONDS
        while not answers(port):
            processes.check()
            if time.monotonic() > deadline:
                raise InputError(f"the Rerun web viewer did not answer within {CONTROL_SECONDS:.0f} s")
            time.sleep(0.2)
        url = web_viewer_url(f"http://{LOCALHOST}:{port}", f"rerun+http://{LOCALHOST}:{grpc}/relay")
        print(f"grasp-viewer: serving the web viewer at {url} (Ctrl-C stops it)")
        webbrowser.open(url)
        process.wait()
        processes.check()


def serve_at_frame(recording: Path, frame: int, port: int) -> None:
    """The web viewer at the frame, through a local catalog server, until Ctrl-C."""
    services = ViewerServices([recording], viewer_port=port)
    with services.running():
        url = services.url(recording.name, frame)
        print(f"grasp-viewer: serving the web viewer at {url} (Ctrl-C stops it)")
        webbrowser.open(url)
        while True:
            time.sleep(1.0)


def register(app: typer.Typer) -> None:
    app.command("view")(view_command)
