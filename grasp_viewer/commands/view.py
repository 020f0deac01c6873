"""`grasp-viewer view REC.rrd [--frame N | --event K] [--web] [--screenshot FILE]`: open a recording in
the Rerun viewer bundled with rerun-sdk, with the time cursor at a frame or an event when asked.

The recording is checked first through the reader (a missing, corrupt or foreign file, a frame it does not
hold, an event it does not have: one line and exit code 2, before any window opens). Everything binds
127.0.0.1 only. The native viewer is the `rerun` binary; a frame is reached through its control API
once the file has loaded. The web viewer opens the file as it is, or, at a frame, through a local
catalog server (grasp_viewer.viewer.serve; see viewer.links for why). --screenshot runs the native viewer
headless, saves a PNG of it at the frame and quits.
"""

from __future__ import annotations

import subprocess
import sys
import time
import webbrowser
from pathlib import Path
from typing import Annotated

import typer

from grasp_viewer.recording.layout import TIMELINE
from grasp_viewer.recording.reader import open_recording
from grasp_viewer.viewer.links import LOCALHOST, check_frame, event_frame, rerun_binary
from grasp_viewer.viewer.serve import ViewerServices, free_port
from tracker.errors import InputError
from tracker.io.outputs import check_apart

CONTROL_SECONDS = 60.0
"""How long the native viewer may take to start and load the recording before its time is set."""
SETTLE_SECONDS = 3.0
"""Rendering time given to a headless viewer after the seek, before the screenshot."""


def viewer_command(
    recording: Path, web: bool, web_port: int, memory_limit: str | None, control_port: int | None = None
) -> list[str]:
    """The command line that opens `recording` (exposed for tests); control_port: the native viewer's
    own server, through which the time cursor is set."""
    command = [str(rerun_binary()), "--bind", LOCALHOST]
    if web:
        command += ["--web-viewer", "--web-viewer-port", str(web_port)]
    elif control_port is not None:
        command += ["--port", str(control_port)]
    if memory_limit is not None:
        command += ["--memory-limit", memory_limit]
    return [*command, str(recording)]


def seek(
    control_url: str, recording: Path, frame: int, deadline: float, client_type: type | None = None
) -> object:
    """Connect to the viewer at control_url, wait until `recording` has loaded, pause it at `frame`."""
    from rerun.experimental import ViewerClient

    client_class = client_type or ViewerClient
    while True:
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
    """A PNG of the headless native viewer showing the recording at the frame."""
    from rerun.experimental import ViewerClient

    try:
        viewer = ViewerClient.spawn(
            headless=True, port=free_port(), hide_welcome_screen=True, executable_path=str(rerun_binary())
        )
    except ConnectionError:
        # The viewer exits at once when it finds no renderer; its own output above says why.
        raise InputError(
            "--screenshot: the headless Rerun viewer did not start (it needs a Vulkan or OpenGL driver; "
            "on Debian: apt-get install mesa-vulkan-drivers)"
        ) from None
    try:
        viewer.open(str(recording.resolve()))
        seek(viewer.url, recording, frame, time.monotonic() + CONTROL_SECONDS)
        time.sleep(SETTLE_SECONDS)
        viewer.save_screenshot(str(target.resolve()))
    finally:
        viewer.quit()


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
    if web and frame is not None:
        serve_at_frame(recording, frame)
        return
    control = None if web or frame is None else free_port()
    command = viewer_command(recording, web, web_port, memory_limit, control)
    if web:
        print(f"grasp-viewer: serving the web viewer on http://{LOCALHOST}:{web_port} (Ctrl-C stops it)")
    try:
        process = subprocess.Popen(command)
        if control is not None and frame is not None:
            seek(
                f"rerun+http://{LOCALHOST}:{control}/proxy",
                recording,
                frame,
                time.monotonic() + CONTROL_SECONDS,
            )
        code = process.wait()
    except KeyboardInterrupt:
        return
    if code != 0:
        raise typer.Exit(code)


def serve_at_frame(recording: Path, frame: int) -> None:
    """The web viewer at the frame, through a local catalog server, until Ctrl-C."""
    services = ViewerServices([recording])
    try:
        with services.running():
            url = services.url(recording.name, frame)
            print(f"grasp-viewer: {url} (Ctrl-C stops it)")
            webbrowser.open(url)
            while True:
                time.sleep(1.0)
    except KeyboardInterrupt:
        return


def register(app: typer.Typer) -> None:
    app.command("view")(view_command)
