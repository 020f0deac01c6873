"""The test session itself: it leaves the user's Rerun settings alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.helpers import rerun_home
from tests.helpers.walkers import traced_run

RERUN = Path(sys.executable).with_name("rerun")


def test_rerun_settings_go_to_the_sessions_own_folders_not_the_users(tmp_path: Path) -> None:
    from grasp_viewer.recording.writer import RecordingWriter

    before = rerun_home.snapshot(rerun_home.USER_DIRS)
    run = traced_run(frames=2)
    path = tmp_path / "two.rrd"
    with RecordingWriter(path, sequence=run.sequence, config=run.config.to_dict()) as writer:
        for frame in run.frames:
            writer.log_frame(frame.index, frame.result.trace)
    # The CLI writes its analytics queue even with RERUN_ANALYTICS=0 (unless it detects a CI machine,
    # where it writes nothing): here, into the session's folder.
    verified = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, check=False)
    assert verified.returncode == 0, verified.stderr
    assert os.environ["RERUN_ANALYTICS"] == "0"
    # Writing the settings file happens on every machine, so the check below always has something to see.
    disabled = subprocess.run([str(RERUN), "analytics", "disable"], capture_output=True, check=False)
    assert disabled.returncode == 0, disabled.stderr
    assert rerun_home.snapshot(rerun_home.SESSION_DIRS), "rerun wrote nothing: the check proves nothing"
    assert rerun_home.snapshot(rerun_home.USER_DIRS) == before
    assert not set(rerun_home.USER_DIRS) & set(rerun_home.SESSION_DIRS)
