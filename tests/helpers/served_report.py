"""A report served as `grasp-viewer report R.html --serve` serves it (its web viewer and catalog server
too), for tests that follow its links; and a plain GET on 127.0.0.1."""

from __future__ import annotations

import contextlib
import http.client
import threading
from collections.abc import Iterator
from pathlib import Path

from grasp_viewer.viewer.links import linked_recordings
from grasp_viewer.viewer.serve import ViewerServices, report_server


@contextlib.contextmanager
def served(report: Path) -> Iterator[tuple[int, ViewerServices]]:
    """(the report server's port, the viewer services) while the report is served."""
    services = ViewerServices(linked_recordings(report.read_text(), report.parent))
    with services.running():
        server = report_server(report, services, 0)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            yield int(server.server_address[1]), services
        finally:
            server.shutdown()
            server.server_close()


def get(port: int, path: str) -> http.client.HTTPResponse:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.request("GET", path)
    return connection.getresponse()
