"""`grasp-viewer diff SPLIT_DIR`: both associations on every sequence of a benchmark split.

Each sequence is one task (backends.finished_tasks: the process pool, or Ray) that does what `diff SEQ`
does (triage.service.diff_sequence on the sequence's own cached perception) and writes the sequence's
side-by-side recording and report; it sends back a SequenceDiff, the sequence's row of the index report
(split_report), or a SequenceFailure saying in one line why it failed (the other sequences go on, and
the index lists it with its reason). Every output is checked and claimed here before the first task
starts. Ctrl-C keeps the sequences that finished: their files stay, and the index lists them and names
the others.
"""

from __future__ import annotations

import dataclasses
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grasp_viewer.report.diff_report import write_report
from grasp_viewer.run.choices import PerceptionChoice, RunOptions, TrackerChoice
from grasp_viewer.run.inputs import run_inputs
from grasp_viewer.run.providers import cache_ground_truth
from grasp_viewer.run.service import RecordMode, SequenceSpec, check_ground_truth_of
from grasp_viewer.studies.backends import Backend, finished_tasks
from grasp_viewer.studies.jobs import expand_sequences
from grasp_viewer.triage.fragment_causes import fragment_counts
from grasp_viewer.triage.service import ComparedRuns, diff_sequence, output_stem
from grasp_viewer.triage.switch_causes import cause_counts
from tracker.errors import InputError, first_line
from tracker.io.mot_sequence import is_mot_sequence
from tracker.io.outputs import check_apart
from tracker.metrics import Benchmark
from tracker.perception.cache import PerceptionCache, default_cache_root


def is_split(spec: str) -> bool:
    """A folder that is not itself a sequence: a split (open_sequences says which, if it is neither)."""
    path = Path(spec)
    return path.is_dir() and not is_mot_sequence(path)


@dataclass(frozen=True)
class SplitTask:
    """One sequence's diff, as plain data for a worker."""

    name: str
    sequence: SequenceSpec
    runs: dict[str, TrackerChoice]
    """The runs to compare, by name (triage.runs.parse_runs)."""
    perception: PerceptionChoice
    recording: Path
    """The side-by-side recording (not written when mode is None)."""
    report: Path
    mode: RecordMode | None
    benchmark: Benchmark | None


@dataclass(frozen=True)
class SequenceDiff:
    """A finished sequence as the index shows it."""

    name: str
    report: Path
    recording: Path | None
    frames: int
    idsw: dict[str, int | None]
    """Run -> its ID switches (None without ground truth)."""
    only_in: dict[str, int]
    """Run -> the ID switches only it makes."""
    causes: dict[str, dict[str, int]]
    """Run -> cause id -> switches it explains."""
    fragments: dict[str, dict[str, int]] = field(default_factory=dict)
    """Run -> fragmentation cause id -> fragmentations it explains (empty without ground truth)."""

    @property
    def difference(self) -> int | None:
        """ID switches of the first run minus those of the second (by default iou2d minus voxel: positive
        where voxel IoU avoids switches)."""
        first, second = list(self.idsw.values())[:2]
        return None if first is None or second is None else first - second

    @classmethod
    def of(cls, task: SplitTask, compared: ComparedRuns) -> SequenceDiff:
        diff = compared.report
        return cls(
            task.name,
            task.report,
            compared.recording,
            diff.frames_compared,
            {name: run.idsw for name, run in diff.runs.items()},
            {name: len(events) for name, events in diff.only_in.items()},
            {name: dict(cause_counts(run.events)) for name, run in diff.runs.items()},
            {
                name: dict(fragment_counts(run.fragments))
                for name, run in diff.runs.items()
                if run.fragments is not None
            },
        )

    def to_json(self) -> dict[str, Any]:
        values = dataclasses.asdict(self)
        values.update(
            report=str(self.report),
            recording=None if self.recording is None else str(self.recording),
            difference=self.difference,
        )
        return values


@dataclass(frozen=True)
class SequenceFailure:
    """A sequence whose diff failed: its name and why, in one line."""

    name: str
    reason: str
    input_error: bool = True
    """False for a failure that is not bad input (a bug: its traceback went to stderr)."""


@dataclass(frozen=True)
class SplitDiff:
    """What the split's runs gave: the finished sequences (in the split's order), those that failed and
    the ones never compared (Ctrl-C)."""

    split: str
    runs: tuple[str, ...]
    """The compared runs' names, in order."""
    finished: list[SequenceDiff]
    unfinished: list[str] = field(default_factory=list)
    failed: list[SequenceFailure] = field(default_factory=list)

    @property
    def interrupted(self) -> bool:
        return bool(self.unfinished)

    @property
    def total(self) -> int:
        """The split's sequences: compared, failed or not reached."""
        return len(self.finished) + len(self.failed) + len(self.unfinished)

    def ranked(self) -> list[SequenceDiff]:
        """Largest ID-switch difference (either sign) first; sequences without GT last; then by name."""
        return sorted(
            self.finished,
            key=lambda s: (s.difference is None, -abs(s.difference or 0), s.name),
        )

    def totals(self) -> dict[str, dict[str, int]]:
        """Run -> IDSW, only-in and each cause, summed over the finished sequences."""
        out: dict[str, dict[str, int]] = {}
        for name in self.runs:
            total = {"idsw": 0, "only_in": 0}
            for s in self.finished:
                total["idsw"] += s.idsw[name] or 0
                total["only_in"] += s.only_in[name]
                for cause, count in s.causes[name].items():
                    total[cause] = total.get(cause, 0) + count
            out[name] = total
        return out

    def fragment_totals(self) -> dict[str, dict[str, int]]:
        """Run -> fragmentation cause -> fragmentations it explains, over the finished sequences."""
        out: dict[str, dict[str, int]] = {name: {} for name in self.runs}
        for s in self.finished:
            for name, counts in s.fragments.items():
                for cause, count in counts.items():
                    out[name][cause] = out[name].get(cause, 0) + count
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "split": self.split,
            "runs": list(self.runs),
            "sequences": [s.to_json() for s in self.ranked()],
            "unfinished": self.unfinished,
            "failed": [{"name": f.name, "reason": f.reason} for f in self.failed],
            "totals": self.totals(),
        }


def diff_task(task: SplitTask) -> SequenceDiff | SequenceFailure:
    """In a worker: both runs on one sequence, its recording and report written; KeyboardInterrupt when
    Ctrl-C stopped a run (then nothing of the sequence is written). A sequence that fails gives its reason
    instead, so that the others go on: bad input in its one line, anything else (a bug) as the
    exception's first line, its traceback printed here."""
    options = RunOptions(frames=task.sequence.frames, benchmark=task.benchmark, progress=False)
    try:
        compared = diff_sequence(
            task.sequence.open(),
            task.runs,
            task.perception,
            recording_path=task.recording,
            mode=task.mode,
            options=options,
        )
    except InputError as error:
        return SequenceFailure(task.name, str(error))
    except Exception as error:
        traceback.print_exc()
        return SequenceFailure(task.name, f"{type(error).__name__}: {first_line(error)}", input_error=False)
    if compared is None:
        raise KeyboardInterrupt  # the run kept its frames; a sequence's diff of part of it is not shown
    write_report(
        task.report, compared.report, compared.frames, compared.no_images, compared.linked_recordings
    )
    return SequenceDiff.of(task, compared)


def split_tasks(
    spec: str,
    tracker: TrackerChoice,
    runs: dict[str, TrackerChoice],
    choice: PerceptionChoice,
    *,
    folder: Path,
    mode: RecordMode | None,
    options: RunOptions,
    index: Mapping[str, Path | None],
) -> list[SplitTask]:
    """One task per sequence, outputs named as `diff SEQ` names them in `folder`; InputError (before
    any run) for ground truth evaluation would refuse, or an output (a sequence's, or the index files:
    flag -> path) that would replace an input."""
    if not choice.no_cache:
        # Workers (Ray's above all) may run in another folder: the cache is named absolutely.
        cache = Path(choice.cache_dir or default_cache_root()).resolve()
        choice = dataclasses.replace(choice, cache_dir=cache)
    tasks = []
    for sequence_spec, sequence in expand_sequences([spec], options.seed, options.frames):
        if not choice.no_cache:
            # The check renders a scenario's ground truth; its runs then read it from the cache.
            cache_ground_truth(sequence, PerceptionCache(choice.cache_dir, recompute=choice.recompute))
        check_ground_truth_of(sequence, options.benchmark)
        stem = output_stem(sequence, tracker, choice, options.frames, runs)
        inputs = run_inputs(sequence, choice)
        check_apart({"the recording": folder / f"{stem}.rrd", "the report": folder / f"{stem}.html"}, inputs)
        check_apart(index, inputs)
        tasks.append(
            SplitTask(
                sequence.info.name,
                sequence_spec,
                runs,
                choice,
                folder / f"{stem}.rrd",
                folder / f"{stem}.html",
                mode,
                options.benchmark,
            )
        )
    return tasks


def split_outputs(tasks: list[SplitTask], index: tuple[Path | None, ...]) -> list[Path]:
    """Every file the split's diff writes: each sequence's recording and report, then `index` (the
    index report, its JSON); InputError when an index file is also a sequence's."""
    outputs = [p for t in tasks for p in (None if t.mode is None else t.recording, t.report) if p is not None]
    for path in index:
        if path is not None and path in outputs:
            raise InputError(f"{path}: is also a sequence's output; choose another --report or --json")
    return outputs + [p for p in index if p is not None]


def diff_split(
    tasks: list[SplitTask],
    split: str,
    *,
    backend: Backend,
    workers: int | None,
    address: str | None,
    progress: bool,
) -> SplitDiff:
    """Every task on the backend (their outputs claimed by the caller, split_outputs): what finished,
    what failed (each with its reason), and, when Ctrl-C stopped it, what was not compared."""
    finished: dict[int, SequenceDiff] = {}
    failed: dict[int, SequenceFailure] = {}
    try:
        for i, result in finished_tasks(
            diff_task,
            tasks,
            backend=backend,
            workers=workers,
            address=address,
            progress=progress,
            description=f"diff {split}",
            unit="sequences",
        ):
            if isinstance(result, SequenceFailure):
                failed[i] = result
            else:
                finished[i] = result
    except KeyboardInterrupt:
        pass  # the finished sequences are kept; the index names the others
    return SplitDiff(
        split,
        tuple(tasks[0].runs) if tasks else (),
        [finished[i] for i in sorted(finished)],
        [t.name for i, t in enumerate(tasks) if i not in finished and i not in failed],
        [failed[i] for i in sorted(failed)],
    )
