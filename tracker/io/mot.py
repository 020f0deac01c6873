"""MOTChallenge text formats: det.txt, gt.txt, results files and seqinfo.ini.

Every reader validates as it parses and raises MotFormatError naming the file and the 1-based line,
so a CLI can print one line and exit 2. Writers write to a temporary file and rename it into place, so
a results file is never left half-written.
"""

from __future__ import annotations

import configparser
import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracker.errors import InputError
from tracker.io.atomic import atomic_file


class MotFormatError(InputError):
    """A MOTChallenge file that cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class SequenceInfo:
    """The [Sequence] section of seqinfo.ini."""

    name: str
    length: int
    width: int
    height: int
    frame_rate: float
    image_dir: str = "img1"
    image_ext: str = ".jpg"


def read_seqinfo(path: Path) -> SequenceInfo:
    """Parse seqinfo.ini; missing or non-numeric required keys raise MotFormatError."""
    parser = configparser.ConfigParser()
    try:
        with Path(path).open(encoding="utf-8") as handle:
            parser.read_file(handle)
    except (OSError, configparser.Error) as error:
        raise MotFormatError(f"{path}: cannot read seqinfo.ini ({error})") from None
    if "Sequence" not in parser:
        raise MotFormatError(f"{path}: no [Sequence] section")
    section = parser["Sequence"]

    def number(key: str, kind: type) -> int | float:
        if key not in section:
            raise MotFormatError(f"{path}: [Sequence] has no {key}")
        try:
            value = kind(section[key])
        except ValueError:
            raise MotFormatError(f"{path}: {key}={section[key]!r} is not a number") from None
        if value <= 0:
            raise MotFormatError(f"{path}: {key}={section[key]!r} must be positive")
        return value

    return SequenceInfo(
        name=section.get("name", Path(path).parent.name),
        length=int(number("seqLength", int)),
        width=int(number("imWidth", int)),
        height=int(number("imHeight", int)),
        frame_rate=float(number("frameRate", float)),
        image_dir=section.get("imDir", "img1"),
        image_ext=section.get("imExt", ".jpg"),
    )


def _parse_rows(path: Path, min_columns: int, what: str) -> list[tuple[int, list[float]]]:
    """(line number, values) of every non-blank line; comma or whitespace separated."""
    rows = []
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise MotFormatError(f"{path}: cannot read {what} ({error})") from None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        fields = list(stripped.replace(",", " ").split())
        if len(fields) < min_columns:
            raise MotFormatError(
                f"{path}:{number}: {what} line has {len(fields)} columns, needs at least {min_columns}"
            )
        try:
            values = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise MotFormatError(f"{path}:{number}: {bad!r} is not a number") from None
        if not all(math.isfinite(v) for v in values[:min_columns]):
            raise MotFormatError(f"{path}:{number}: {what} line has NaN or infinite values")
        rows.append((number, values))
    return rows


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _frame_number(path: Path, number: int, value: float) -> int:
    if value != int(value) or value < 1:
        raise MotFormatError(f"{path}:{number}: frame {value:g} must be a positive integer")
    return int(value)


@dataclass(frozen=True)
class Detections:
    """Detections of a sequence: per frame an (N, 5) array x1, y1, x2, y2, score, in file row order."""

    by_frame: dict[int, np.ndarray]
    source: Path

    def frame(self, index: int) -> np.ndarray:
        return self.by_frame.get(index, np.empty((0, 5)))

    @property
    def last_frame(self) -> int:
        return max(self.by_frame, default=0)

    @property
    def count(self) -> int:
        return sum(a.shape[0] for a in self.by_frame.values())


def read_detections(path: Path) -> Detections:
    """Read a MOT det file: 7 columns (frame, id, x, y, w, h, score), 10 (MOT15/16), or 5 (no id).

    The 5-column variant is frame, x, y, w, h (score 1). Widths and heights must be positive.
    """
    path = Path(path)
    rows = _parse_rows(path, 5, "detection")
    frames: dict[int, list[list[float]]] = {}
    for number, values in rows:
        if len(values) == 5:
            frame_value, x, y, w, h = values
            score = 1.0
        elif len(values) >= 7:
            frame_value, _, x, y, w, h, score = values[:7]
        else:
            raise MotFormatError(f"{path}:{number}: detection line has 6 columns; expected 5, 7 or 10")
        if not math.isfinite(score):
            raise MotFormatError(f"{path}:{number}: score is NaN or infinite")
        if w <= 0 or h <= 0:
            raise MotFormatError(f"{path}:{number}: box width {w:g} and height {h:g} must be positive")
        frame = _frame_number(path, number, frame_value)
        frames.setdefault(frame, []).append([x, y, x + w, y + h, score])
    return Detections({f: np.array(v, dtype=np.float64) for f, v in frames.items()}, path)


@dataclass(frozen=True)
class GroundTruth:
    """Ground truth rows as arrays (one entry per row, file order).

    MOT15 files have 10 columns: a flag in column 7 ("consider" 1/0, or -1 unused) and world
    coordinates (or -1) in columns 8-10, read here into `classes`/`visibility` as they are. MOT16/17/20
    and DanceTrack files have 9: consider flag, class and visibility in columns 7-9.
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    """(N, 4) x, y, w, h (MOTChallenge's top-left width height)."""
    consider: np.ndarray
    classes: np.ndarray
    visibility: np.ndarray
    source: Path
    lines: np.ndarray | None = None
    """1-based line of each row in `source`, for error messages."""
    columns: int = 0
    """The most columns any row has: 10 in MOT15 files, 9 in MOT16/17/20 and DanceTrack files."""

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def until(self, last_frame: int) -> GroundTruth:
        """The rows of frames 1..last_frame (to evaluate a run that stopped early)."""
        keep = self.frames <= last_frame
        return dataclasses.replace(
            self,
            frames=self.frames[keep],
            ids=self.ids[keep],
            boxes=self.boxes[keep],
            consider=self.consider[keep],
            classes=self.classes[keep],
            visibility=self.visibility[keep],
            lines=None if self.lines is None else self.lines[keep],
        )


def read_ground_truth(path: Path) -> GroundTruth:
    """Read gt.txt (MOT15: 10 columns with -1 for class/visibility; MOT16/17/20: 9 columns)."""
    path = Path(path)
    rows = _parse_rows(path, 6, "ground-truth")
    frames, ids, boxes, consider, classes, visibility = [], [], [], [], [], []
    for number, values in rows:
        frames.append(_frame_number(path, number, values[0]))
        if values[1] != int(values[1]):
            raise MotFormatError(f"{path}:{number}: id {values[1]:g} is not an integer")
        ids.append(int(values[1]))
        boxes.append(values[2:6])
        consider.append(values[6] if len(values) > 6 else 1.0)
        classes.append(values[7] if len(values) > 7 else -1.0)
        visibility.append(values[8] if len(values) > 8 else -1.0)
    return GroundTruth(
        frames=np.array(frames, dtype=np.int64),
        ids=np.array(ids, dtype=np.int64),
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4),
        consider=np.array(consider, dtype=np.float64),
        classes=np.array(classes, dtype=np.float64),
        visibility=np.array(visibility, dtype=np.float64),
        source=path,
        lines=np.array([number for number, _ in rows], dtype=np.int64),
        columns=max((len(values) for _, values in rows), default=0),
    )


@dataclass(frozen=True)
class TrackResults:
    """Tracker output rows (file order): frame, id, x, y, w, h, score."""

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    source: Path | None = None
    classes: np.ndarray | None = None
    """Column 8 where a row has it, else 1: TrackEval reads it as the class and evaluates only class <= 1."""
    lines: np.ndarray | None = None
    """1-based line of each row in `source`, for error messages."""

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def read_results(path: Path) -> TrackResults:
    """Read a MOT results file; ids must be integers and boxes finite."""
    path = Path(path)
    rows = _parse_rows(path, 6, "results")
    frames, ids, boxes, scores, classes = [], [], [], [], []
    for number, values in rows:
        frames.append(_frame_number(path, number, values[0]))
        if values[1] != int(values[1]):
            raise MotFormatError(f"{path}:{number}: track id {values[1]:g} is not an integer")
        ids.append(int(values[1]))
        boxes.append(values[2:6])
        scores.append(values[6] if len(values) > 6 else 1.0)
        classes.append(values[7] if len(values) > 7 else 1.0)
    return TrackResults(
        frames=np.array(frames, dtype=np.int64),
        ids=np.array(ids, dtype=np.int64),
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4),
        scores=np.array(scores, dtype=np.float64),
        source=path,
        classes=np.array(classes, dtype=np.float64),
        lines=np.array([number for number, _ in rows], dtype=np.int64),
    )


def format_results(rows: Iterable[tuple[int, int, np.ndarray]]) -> str:
    """MOT results text: `frame,id,x,y,w,h,1,-1,-1,-1` per (frame, track id, x1 y1 x2 y2) row, 6 decimals."""
    lines = []
    for frame, track_id, box in rows:
        x1, y1, x2, y2 = (float(v) for v in box[:4])
        lines.append(f"{frame},{track_id},{x1:.6f},{y1:.6f},{x2 - x1:.6f},{y2 - y1:.6f},1,-1,-1,-1\n")
    return "".join(lines)


def write_atomic(path: Path, text: str) -> None:
    """Write text to path atomically (see tracker.io.atomic)."""
    with atomic_file(path, text=True) as out:
        out.write(text)
