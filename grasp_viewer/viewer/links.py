"""Where the viewer opens: the frame of an event, and the Rerun URLs and command lines that put the
time cursor there.

Rerun sets the web viewer's time cursor from a `#when=<timeline>@<value>` fragment on a dataset segment
URL of a catalog server (`rerun+http://HOST:PORT/dataset/<ENTRY_ID>?segment_id=<ID>#when=frame@N`), as
0.41 did and 0.47 still does; so the web viewer reaches a frame through a local catalog server
(serve.py), and the native viewer through its control API (rerun.Viewer.set_time) once the file has
loaded. A served report links each event to `open?recording=NAME&frame=N` (report_link), which the
server resolves. Every web viewer URL asks for analytics off (`analytics=off`, which the page reads when
the server that serves it does not set the mode itself).
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
import urllib.parse
from pathlib import Path

from grasp_viewer.recording.layout import TIMELINE
from grasp_viewer.recording.reader import Recording
from grasp_viewer.recording.recorded import RecordedEvent
from tracker.errors import InputError

ANALYTICS_OFF = "analytics=off"
"""The web viewer page's query parameter that turns Rerun's analytics off."""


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


def time_fragment(frame: int) -> str:
    """The URL fragment that sets the time cursor of the `frame` timeline."""
    return f"#when={TIMELINE}@{int(frame)}"


def segment_url(catalog: str, dataset_id: str, segment_id: str, frame: int | None) -> str:
    """A recording (segment) of a catalog server's dataset, at a frame when given."""
    query = urllib.parse.urlencode({"segment_id": segment_id})
    return f"{catalog}/dataset/{dataset_id}?{query}" + ("" if frame is None else time_fragment(frame))


def web_viewer_url(viewer: str, data_url: str) -> str:
    """The web viewer page (served at `viewer`) opening `data_url`, with analytics off; the viewer takes
    the data URL, fragment included, URL-encoded in its `url` query parameter."""
    return f"{viewer}/?url={urllib.parse.quote(data_url, safe='')}&{ANALYTICS_OFF}"


def view_command_line(recording: Path, frame: int | None) -> str:
    """The grasp-viewer command that opens the recording at the frame, for people to copy."""
    where = "" if frame is None else f" --frame {int(frame)}"
    return f"grasp-viewer view {shlex.quote(str(recording))}{where}"


def event_frame(recording: Recording, spec: str) -> tuple[int, RecordedEvent]:
    """The frame of `--event SPEC`: `K` is the K-th ID switch (1-based, as `replay` numbers them),
    `KIND:K` the K-th event of that kind (birth, death, lost, reupdated, recovered, id_switch)."""
    kind, sep, number = spec.rpartition(":")
    if not sep:
        kind = "id_switch"
    try:
        index = int(number)
    except ValueError:
        index = 0
    if index < 1:
        raise InputError(f"--event {spec!r}: expected K or KIND:K with K a number from 1")
    events = recording.events([kind])
    if index > len(events):
        held = f"holds {len(events)} {kind} event{'s' * (len(events) != 1)}"
        raise InputError(f"--event {spec}: {recording.path} {held}")
    event = events[index - 1]
    return event.frame, event


def check_frame(recording: Recording, frame: int) -> None:
    """InputError naming --frame when the recording does not hold the frame."""
    frames = recording.frames
    if frame not in frames:
        span = f"{frames[0]}..{frames[-1]}" if frames.size else "none"
        raise InputError(f"--frame {frame}: not in {recording.path} (frames {span})")


# --- a served report's links ------------------------------------------------------------------------
OPEN_ROUTE = "open"
LINK_PATTERN = re.compile(r'href="open\?recording=([^"&]+)&amp;frame=\d+"')


def report_link(recording: Path, frame: int) -> str:
    """A report's link to a recording (in the report's folder) at a frame, resolved when served."""
    query = urllib.parse.urlencode({"recording": recording.name, "frame": int(frame)})
    return f"{OPEN_ROUTE}?{query}"


def linked_recordings(html: str, folder: Path) -> list[Path]:
    """The recordings a report links to (see report_link), in its folder."""
    names = sorted({urllib.parse.unquote_plus(n) for n in LINK_PATTERN.findall(html)})
    return [folder / name for name in names]
