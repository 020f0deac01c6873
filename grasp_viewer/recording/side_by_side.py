"""The side-by-side recording of `grasp-viewer diff`: several complete runs in one file.

Each run's chunks, as its own RecordingWriter wrote them, move under /runs/<run name> (so
/runs/voxel/world/camera/image/rgb, /runs/voxel/__properties/config, ...) without being decoded; a
TextLog of the differences goes to /diff, a `grasp_viewer` property lists the runs, and a blueprint puts
the runs next to each other. The reader opens one run of it as it opens a single-run file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr

from grasp_viewer.recording.blueprint import side_by_side_blueprint
from grasp_viewer.recording.file_sink import abandon, flush
from grasp_viewer.recording.layout import (
    APPLICATION_ID,
    DIFF_LOG,
    LAYOUT_VERSION,
    PARTIAL_SUFFIX,
    TIMELINE,
    TOOL,
    remove_stale_partials,
    run_root,
)
from tracker.io.atomic import create_temporary

CHUNKS_PER_FLUSH = 64
"""Chunks copied into the side-by-side recording between flushes to its file."""


@dataclass(frozen=True)
class DiffNote:
    """A line of a side-by-side recording's difference log, at a frame."""

    frame: int
    text: str
    level: str = "INFO"


def write_side_by_side(
    path: Path | str,
    runs: Mapping[str, Path],
    *,
    configs: Mapping[str, Mapping[str, Any]],
    with_images: bool,
    notes: Sequence[DiffNote] = (),
    title: str = "",
    application_id: str = APPLICATION_ID,
) -> None:
    """One recording holding the complete recordings `runs` (run name -> .rrd written by RecordingWriter)
    side by side, each under run_root(name), with `notes` at DIFF_LOG (see the module docstring).

    configs: run name -> its TrackerConfig.to_dict(), for the blueprint. Written to a partial file of
    this process's own (as RecordingWriter does) and renamed when complete; on any error (Ctrl-C too)
    the partial file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial, handle = create_temporary(path, suffix=PARTIAL_SUFFIX, hidden=False)
    os.close(handle)  # Rerun opens the file itself
    rec = rr.RecordingStream(application_id, recording_id=path.stem)
    try:
        rec.save(partial, default_blueprint=side_by_side_blueprint(configs, with_images=with_images))
        rec.send_recording_name(title or " | ".join(runs))
        rec.send_property(
            "grasp_viewer",
            rr.AnyValues(
                tool=TOOL,
                layout_version=LAYOUT_VERSION,
                kind="side_by_side",
                runs_json=json.dumps(list(runs)),
            ),
        )
        for name, source in runs.items():
            root = run_root(name)
            # The chunks move as they are (no decoding); "/" (the annotation context) becomes the root.
            # Read as a stream and flushed every few chunks, so memory stays that of a few chunks (a
            # store, or one send of all chunks, holds the whole run: 4x the file here).
            for count, chunk in enumerate(rr.chunk.RrdReader(source).stream(), start=1):
                rec.send_chunks([chunk.with_entity_path(root + chunk.entity_path.rstrip("/"))])
                if count % CHUNKS_PER_FLUSH == 0:
                    flush(rec, partial)
        for note in notes:
            rec.set_time(TIMELINE, sequence=note.frame)
            rec.log(DIFF_LOG, rr.TextLog(note.text, level=note.level))
        flush(rec, partial)
        rec.disconnect()
        partial.replace(path)
        remove_stale_partials(path)
    except BaseException:
        abandon(rec)
        partial.unlink(missing_ok=True)
        raise
