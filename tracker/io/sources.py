"""Turn what a user names on the command line into sequences: a scenario, a MOT folder, a split, a video."""

from __future__ import annotations

from pathlib import Path

from tracker.errors import InputError
from tracker.io.mot_sequence import MotSequence, is_mot_sequence, open_split
from tracker.io.sequence import Sequence
from tracker.io.video import VIDEO_SUFFIXES, VideoSequence


def scenario_names() -> list[str]:
    from tracker.io.synthetic import SCENARIOS

    return list(SCENARIOS)


def open_sequences(spec: str, seed: int | None = None, frames: int | None = None) -> list[Sequence]:
    """The sequences named by spec: a synthetic scenario name (`demo`, or `scenario:demo`), a MOTChallenge
    sequence folder, a split folder holding several, or a video file. seed and frames apply to scenarios
    (their seed and rendered length)."""
    name = spec.removeprefix("scenario:")
    path = Path(spec)
    if not spec.startswith("scenario:") and name in scenario_names() and (path.exists() or path.is_symlink()):
        kind = "folder" if path.is_dir() else "file"
        raise InputError(
            f"{spec}: names both the scenario {name} and the {kind} ./{spec} here; write scenario:{name} "
            f"for the scenario or ./{spec} for the {kind}"
        )
    if spec.startswith("scenario:") or name in scenario_names():
        from tracker.io.synthetic import load_scenario

        return [load_scenario(name, seed=0 if seed is None else seed, frames=frames)]
    if path.is_dir():
        if is_mot_sequence(path):
            return [MotSequence(path)]
        return open_split(path)
    if path.is_file():
        if path.suffix.lower() in VIDEO_SUFFIXES:
            return [VideoSequence(path)]
        raise InputError(f"{path}: not a video file (known suffixes: {', '.join(sorted(VIDEO_SUFFIXES))})")
    raise InputError(
        f"{spec}: no such folder or file, and not a scenario (known: {', '.join(scenario_names())})"
    )
