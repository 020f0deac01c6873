"""A real `grasp-viewer` command whose pool workers (forked from the forkserver, so no patch made in the
command's own process reaches them) pause at the N-th tracker update of their first task and say so, for
tests that signal the command while its workers run. As with paused_run, nothing depends on timing: the
test waits until every worker has said "paused", acts, and lets them go on with release().

The pause comes from a sitecustomize module on PYTHONPATH, which every Python process of the command
imports at start (the command, the forkserver, each worker): it patches GraspTracker.update when
tracker.grasptrack is first imported. A pausing worker sleeps in short steps, so a signal's handler runs
there at once.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from tests.helpers.paused_run import ignoring

SITECUSTOMIZE = """
import importlib.abc
import importlib.util
import os
import sys
import time

PAUSES = os.environ["GRASP_TEST_PAUSES"]
AT = int(os.environ["GRASP_TEST_PAUSE_AT"])


class PauseTracking(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name != "tracker.grasptrack":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        run_module = spec.loader.exec_module

        def exec_module(module):
            run_module(module)
            update, calls = module.GraspTracker.update, []

            def paused_update(self, inputs):
                calls.append(1)
                if len(calls) == AT:
                    open(os.path.join(PAUSES, f"paused-{os.getpid()}"), "w").close()
                    while not os.path.exists(os.path.join(PAUSES, "go")):
                        time.sleep(0.02)
                return update(self, inputs)

            module.GraspTracker.update = paused_update

        spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, PauseTracking())
"""


def start(
    folder: Path, at: int, *args: str | Path, ignored: tuple[int, ...] = (), **environment: str
) -> subprocess.Popen[str]:
    """`grasp-viewer ARGS` in a session of its own (a group to signal as a terminal would), its workers
    pausing at their `at`-th tracker update, started with `ignored` signals ignored (paused_run.start).
    folder: a fresh folder for the module and the pause marks; environment: more variables."""
    site = folder / "site"
    site.mkdir(parents=True)
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    pauses = folder / "pauses"
    pauses.mkdir()
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    env = {
        **os.environ,
        "PYTHONPATH": path,
        "GRASP_TEST_PAUSES": str(pauses),
        "GRASP_TEST_PAUSE_AT": str(at),
        "RERUN_ANALYTICS": "0",
        **environment,
    }
    return subprocess.Popen(
        [sys.executable, "-m", "grasp_viewer", *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=ignoring(ignored),
    )


def wait_until_paused(process: subprocess.Popen[str], folder: Path, workers: int) -> list[int]:
    """The pids of the `workers` paused workers, once they all are (no deadline but the command's end)."""
    pauses = folder / "pauses"
    while True:
        paused = sorted(int(p.name.removeprefix("paused-")) for p in pauses.glob("paused-*"))
        if len(paused) >= workers:
            return paused
        if process.poll() is not None:
            raise AssertionError(f"the command ended before its workers paused: {process.communicate()[1]}")
        time.sleep(0.05)


def release(folder: Path) -> None:
    """Let every paused worker go on."""
    (folder / "pauses" / "go").touch()


def descendants(pid: int) -> list[int]:
    """Every live process below `pid` (from /proc: children of children)."""
    found, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                children = [int(c) for c in (task / "children").read_text().split()]
            except OSError:  # the task ended meanwhile
                continue
            found += children
            frontier += children
    return found


def alive(pid: int) -> bool:
    """Whether a process with this pid runs (a zombie, already ended, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"
