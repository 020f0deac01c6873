"""Flags shared by several commands: the tracker and perception flag groups, and single options.

A command declares a parameter typed by a group (TrackerChoice, PerceptionChoice, RunOptions,
SweepOptions); `expand_options` replaces it in the signature Typer sees by the group's flags
(tracker_flags.py, perception_flags.py) and hands the command the built object. So a flag means
the same thing in `run`, `diff`, `replay`, `ablate` and `tune`, and is declared and documented once.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_viewer.flags.perception_flags import PERCEPTION_FLAGS, perception_choice
from grasp_viewer.flags.tracker_flags import resolve_tracker, tracker_flags
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.studies.backends import SweepOptions
from grasp_viewer.viewer.ports import DEFAULT_REPORT_PORT, MAX_PORT
from tracker.errors import InputError
from tracker.metrics import Benchmark
from tracker.metrics.preprocess import parse_benchmark


def expand_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Replace parameters annotated TrackerChoice / PerceptionChoice by their flag groups (see module doc).

    The group parameters must be keyword-only (after `*`), so their flags can follow the command's own.
    """
    signature = inspect.signature(command, eval_str=True)
    expanded: list[inspect.Parameter] = []
    groups: dict[str, tuple[list[str], Callable[..., Any]]] = {}
    for parameter in signature.parameters.values():
        group = GROUPS.get(parameter.annotation)
        if group is None:
            expanded.append(parameter)
            continue
        flags_of, build = group
        flags = flags_of()
        groups[parameter.name] = (list(flags), build)
        expanded.extend(
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=annotation, default=default)
            for name, (annotation, default) in flags.items()
        )

    @functools.wraps(command)
    def wrapper(**values: Any) -> Any:
        for name, (flag_names, build) in groups.items():
            values[name] = build(**{flag: values.pop(flag) for flag in flag_names})
        return command(**values)

    names = [p.name for p in expanded]
    if len(names) != len(set(names)):
        raise TypeError(f"{command.__name__}: a flag group repeats one of its parameters")
    # Typer reads the signature and the type hints; both must describe the expanded flags, evaluated
    # (the command's module may use string annotations that do not resolve from here). A function takes
    # any attribute; mypy knows only the ones every function has.
    wrapper.__signature__ = signature.replace(parameters=expanded)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in expanded}
    return wrapper


# --- single options ----------------------------------------------------------------------------------
def _benchmark(name: str | None) -> Benchmark | None:
    """Checked when the command line is read, before any work (one line and exit code 2 if unknown)."""
    return None if name is None else parse_benchmark(name)


def seed_value(seed: int | None) -> int | None:
    """--seed: a scenario seed is a non-negative integer (numpy's random streams refuse others)."""
    if seed is not None and seed < 0:
        raise InputError(f"--seed {seed}: a seed is a whole number of 0 or more")
    return seed


Frames = Annotated[
    int | None,
    typer.Option(
        "--frames",
        min=1,
        help="Track only frames 1..N (scenarios are rendered N frames long). (default: all)",
        show_default=False,
    ),
]
Seed = Annotated[
    int | None,
    typer.Option(
        "--seed", help="Seed of a synthetic scenario. (default: 0)", show_default=False, callback=seed_value
    ),
]
BenchmarkRules = Annotated[
    str | None,
    typer.Option(
        "--benchmark",
        help="Evaluation rules where there is ground truth: MOT15, MOT16, MOT17, MOT20 or DanceTrack. "
        "(default: inferred per sequence)",
        show_default=False,
        callback=_benchmark,
    ),
]
ShowProgress = Annotated[bool, typer.Option("--progress/--no-progress", help="Show progress bars.")]


# --- options of the sweep commands (ablate, tune) ------------------------------------------------------
Sequences = Annotated[
    list[str],
    typer.Argument(
        help="Sequences with ground truth: synthetic scenario names (`demo`, `crossing`, ...), MOTChallenge "
        "sequence folders or split folders. Several are combined as TrackEval's COMBINED_SEQ.",
        show_default=False,
    ),
]
BackendName = Annotated[
    str,
    typer.Option(
        "--backend",
        help="Where the runs go: `process` (a local process pool) or `ray` (Ray; needs "
        # rich markup: "\\[" keeps the extra's brackets.
        '`pip install "grasp-viewer\\[ray]"`).',
    ),
]
Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        min=1,
        help="Parallel runs: pool processes, or CPUs of the local Ray (1 = in this process with the "
        "process backend). (default: the number of CPUs)",
        show_default=False,
    ),
]
Address = Annotated[
    str | None,
    typer.Option(
        "--address",
        help="Ray cluster address (e.g. ray://head:10001 or auto); every node needs grasp-viewer and the "
        "perception cache folder. (default: start a local Ray, shut it down afterwards)",
        show_default=False,
    ),
]
JsonPath = Annotated[
    Path | None,
    typer.Option(
        "--json",
        help="Also write the results (every TrackEval field, as fractions, per row or trial, per sequence "
        "and combined, with the configs) to this JSON file (written atomically). (default: no JSON)",
        show_default=False,
    ),
]

ServePort = Annotated[
    int | None,
    typer.Option(
        "--serve-port",
        min=0,
        max=MAX_PORT,
        help=f"HTTP port of the served report: default {DEFAULT_REPORT_PORT}, or a free one when it is "
        "taken; 0 picks a free one.",
        show_default=False,
    ),
]


RUN_FLAGS: dict[str, tuple[Any, Any]] = {
    "frames": (Frames, None),
    "seed": (Seed, None),
    "benchmark": (BenchmarkRules, None),
    "progress": (ShowProgress, True),
}
SWEEP_FLAGS: dict[str, tuple[Any, Any]] = {
    "json_path": (JsonPath, None),
    "backend": (BackendName, "process"),
    "workers": (Workers, None),
    "address": (Address, None),
}

GROUPS: dict[type, tuple[Callable[[], dict[str, tuple[Any, Any]]], Callable[..., Any]]] = {
    TrackerChoice: (tracker_flags, resolve_tracker),
    PerceptionChoice: (lambda: PERCEPTION_FLAGS, perception_choice),
    RunOptions: (lambda: RUN_FLAGS, RunOptions),
    SweepOptions: (lambda: SWEEP_FLAGS, SweepOptions),
}
"""Group type -> (its flags: parameter name -> (annotation, default), what builds it from their values)."""
