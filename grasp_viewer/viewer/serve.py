"""Serving a report with the web viewer beside it, on 127.0.0.1 only: a click on an event opens its
recording in the web viewer with the time cursor at the event's frame, in the recording's own layout.

Three local servers, each bound to 127.0.0.1 on a free port (or the one asked for):
- a Rerun catalog server (`rerun server`) with each linked recording as a dataset of its own: only a
  dataset segment URL takes the `#when=frame@N` fragment (links.py);
- the Rerun web viewer (`rerun --serve-web`);
- the report itself (http.server): `/` and `/<report>.html` serve the page, `/open?recording=NAME&frame=N`
  redirects to the web viewer at that segment and frame. Nothing else is served.

The catalog server keeps a recording's data but not the blueprint embedded in it, so the web viewer
would show Rerun's automatic layout (tried in headless Chromium). Each recording's blueprint is therefore
copied out to an .rbl and registered as its dataset's default blueprint: one dataset per recording, since
a dataset has one default and the runs of a report have layouts of their own (their cues differ).

The catalog server reads a folder of .rrd files and follows no symbolic links, so the recordings are
hard-linked (copied across file systems; migrated copies of recordings written by another Rerun release,
migration.py) into the Rerun processes' temporary folder (rerun_processes.py:
analytics off, removed at the end, no process outliving the command). Nothing says "serving" before
every server answers; SIGTERM and SIGHUP end serving as Ctrl-C does (stop_signals.py).
"""

from __future__ import annotations

import contextlib
import errno
import http.server
import os
import shutil
import threading
import time
import urllib.parse
from collections.abc import Iterator, Sequence
from pathlib import Path

import rerun as rr
from rerun import bindings
from rerun.catalog import DatasetEntry
from rerun_bindings import CatalogClientInternal, DatasetEntryInternal

from grasp_viewer.recording.reader import open_recording
from grasp_viewer.viewer.links import OPEN_ROUTE, linked_recordings, segment_url, web_viewer_url
from grasp_viewer.viewer.migration import for_this_viewer
from grasp_viewer.viewer.ports import DEFAULT_REPORT_PORT, LOCALHOST, answers, chosen_port, free_port
from grasp_viewer.viewer.rerun_processes import RerunProcesses, rerun_processes
from grasp_viewer.viewer.stop_signals import stop_signals_raised
from tracker.errors import InputError

DATASET_PREFIX = "recording"
STARTUP_SECONDS = 60.0
"""How long the catalog server may take to load the recordings."""


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError as error:
        if error.errno not in (errno.EXDEV, errno.EPERM, errno.EMLINK):
            raise
        shutil.copy2(source, target)


def extract_blueprint(recording: Path, target: Path) -> bool:
    """Write the blueprint embedded in `recording` to `target` (.rbl); False when it holds none."""
    reader = rr.chunk.RrdReader(recording)
    stores = reader.blueprints()
    if not stores:
        return False
    # What rerun.blueprint.Blueprint.save does, fed with the recorded blueprint's chunks instead of a
    # Blueprint object: the public API builds blueprint streams only from Blueprint objects.
    stream = rr.RecordingStream._from_native(
        bindings.new_blueprint(
            application_id=stores[0].application_id,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    stream.send_chunks(reader.stream(store=stores[0]))
    bindings.save_blueprint(str(target), stream.to_native())
    return True


class ViewerServices:
    """The catalog server and the web viewer for some recordings; a context manager (running())."""

    def __init__(self, recordings: Sequence[Path], viewer_port: int | None = None) -> None:
        """viewer_port: the web viewer's (checked by the caller: ports.chosen_port); default a free one."""
        self.recordings = list(recordings)
        self.segments = {p.name: open_recording(p).recording_id for p in self.recordings}
        if len(set(self.segments.values())) != len(self.segments):
            raise InputError("the linked recordings share a Rerun recording id; serve them one at a time")
        self._datasets = {p.name: f"{DATASET_PREFIX}-{i}" for i, p in enumerate(self.recordings)}
        """Recording file name -> the name of its dataset on the catalog server."""
        self.catalog_port = free_port()
        self.viewer_port = viewer_port or free_port()
        self.dataset_ids: dict[str, str] = {}
        """Recording file name -> the entry id of its dataset, once running."""

    @property
    def viewer(self) -> str:
        return f"http://{LOCALHOST}:{self.viewer_port}"

    @property
    def catalog(self) -> str:
        return f"rerun+http://{LOCALHOST}:{self.catalog_port}"

    def url(self, name: str, frame: int | None) -> str:
        """The web viewer at the named recording (a file name), at the frame when given."""
        return web_viewer_url(
            self.viewer, segment_url(self.catalog, self.dataset_ids[name], self.segments[name], frame)
        )

    @contextlib.contextmanager
    def running(self) -> Iterator[ViewerServices]:
        with rerun_processes() as processes:
            folder = processes.folder / "datasets"
            datasets: list[str] = []
            blueprints: dict[str, Path] = {}
            for path in self.recordings:
                name = self._datasets[path.name]
                (folder / name).mkdir(parents=True)
                served = folder / name / path.name
                source = for_this_viewer(path, processes)
                if source == path:
                    _link_or_copy(path, served)
                else:
                    source.replace(served)  # a migrated copy (migration.py)
                datasets += ["-d", f"{name}={folder / name}"]
                # Beside the dataset folders, so the catalog server does not load it as a recording.
                blueprint = folder / f"{name}.rbl"
                if extract_blueprint(served, blueprint):
                    blueprints[path.name] = blueprint
            server = ["server", "--host", LOCALHOST, "-p", str(self.catalog_port), *datasets]
            processes.start("catalog server", server)
            # The web viewer's own gRPC relay is not used, but it starts one: on a free port, local too.
            viewer = ["--serve-web", "--bind", LOCALHOST, "--web-viewer-port", str(self.viewer_port)]
            processes.start("web viewer", [*viewer, "--port", str(free_port())])
            entries = self._wait_for_datasets(processes)
            for path in self.recordings:
                entry = entries[self._datasets[path.name]]
                self.dataset_ids[path.name] = str(entry.entry_details().id)
                blueprint = blueprints.get(path.name)
                if blueprint is not None:
                    DatasetEntry(entry).register_blueprint(blueprint.as_uri(), name=f"{path.stem} layout")
            yield self

    def _wait_for_datasets(self, processes: RerunProcesses) -> dict[str, DatasetEntryInternal]:
        """Dataset name -> its catalog entry, once every recording is loaded."""
        wanted = {self._datasets[name]: segment for name, segment in self.segments.items()}
        deadline = time.monotonic() + STARTUP_SECONDS
        while time.monotonic() < deadline:
            processes.check()
            if answers(self.catalog_port) and answers(self.viewer_port):
                with contextlib.suppress(Exception):
                    # The public catalog client needs the [catalog] extra (DataFusion); its binding does not.
                    listed = CatalogClientInternal(self.catalog, None, None, None).datasets(False)
                    found = {d.entry_details().name: d for d in listed}
                    if all(n in found and s in found[n].segment_ids() for n, s in wanted.items()):
                        return {n: found[n] for n in wanted}
            time.sleep(0.2)
        raise InputError(
            f"the Rerun catalog server did not load the recordings within {STARTUP_SECONDS:.0f} s"
        )


class _ReportHandler(http.server.BaseHTTPRequestHandler):
    report: Path
    services: ViewerServices

    def do_GET(self) -> None:
        parsed = urllib.parse.urlsplit(self.path)
        # A name with spaces or non-ASCII letters arrives percent-encoded (UTF-8).
        route = urllib.parse.unquote(parsed.path).lstrip("/")
        if route in ("", self.report.name):
            body = self.report.read_bytes()
            self._reply(200, body, "text/html; charset=utf-8")
        elif route == OPEN_ROUTE:
            query = urllib.parse.parse_qs(parsed.query)
            name = query.get("recording", [""])[0]
            frame = query.get("frame", [""])[0]
            if name not in self.services.segments or not frame.isdigit():
                self._reply(404, b"no such recording or frame\n", "text/plain")
                return
            self.send_response(302)
            self.send_header("Location", self.services.url(name, int(frame)))
            self.end_headers()
        else:
            self._reply(404, b"not found\n", "text/plain")

    def _reply(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: object) -> None:
        """Quiet: the terminal shows where to click, not every request."""


def report_server(report: Path, services: ViewerServices, port: int) -> http.server.ThreadingHTTPServer:
    """The report's HTTP server on 127.0.0.1:port (0: a free one), not yet serving."""
    handler = type("ReportHandler", (_ReportHandler,), {"report": report, "services": services})
    port = chosen_port("--serve-port", port, 0)
    try:
        return http.server.ThreadingHTTPServer((LOCALHOST, port), handler)
    except OSError as error:
        raise InputError(f"--serve-port {port}: cannot listen on {LOCALHOST} ({error.strerror})") from None


def report_url(server: http.server.ThreadingHTTPServer, report: Path) -> str:
    """The served report's address, its name percent-encoded (spaces, non-ASCII letters)."""
    return f"http://{LOCALHOST}:{server.server_address[1]}/{urllib.parse.quote(report.name)}"


def serve_report(report: Path, port: int | None) -> None:
    """Serve the report and its recordings until Ctrl-C (exit 130), SIGTERM or SIGHUP (StopSignal).

    port: the report's HTTP port (0: a free one; None: DEFAULT_REPORT_PORT, or a free one when it is
    taken). Every port is checked before anything starts, and nothing says "serving" before all answer.
    """
    if not report.is_file():
        raise InputError(f"{report}: no such report")
    port = chosen_port("--serve-port", port, DEFAULT_REPORT_PORT)
    recordings = [p for p in linked_recordings(report.read_text(), report.parent) if p.is_file()]
    services = ViewerServices(recordings)
    with stop_signals_raised(), services.running():
        server = report_server(report, services, port)
        where = f"{report_url(server, report)} (web viewer {services.viewer})"
        print(f"grasp-viewer: serving {where}; Ctrl-C stops")
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            while thread.is_alive():
                thread.join(0.5)
        finally:
            server.shutdown()
            server.server_close()
