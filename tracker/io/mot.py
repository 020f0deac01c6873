"""MOTChallenge text formats: det.txt, gt.txt, results files and seqinfo.ini.

Every reader validates as it parses and raises MotFormatError naming the file and the 1-based line,
so a CLI can print one line and exit 2: text must be UTF-8 (a byte-order mark is accepted), numbers
finite, frames and ids integers within MAX_INTEGER, boxes within box_limits.MAX_COORDINATE, sequence
names plain file names (tracker.io.names). Writers write to a temporary file and rename it into place,
so a results file is never left half-written, and never write a non-finite box.
"""

from __future__ import annotations

import configparser
import dataclasses
import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracker.errors import InputError, InputWarning
from tracker.io.atomic import atomic_file
from tracker.io.box_limits import MAX_COORDINATE, image_limit, outside_image
from tracker.io.names import check_sequence_name

MAX_INTEGER = 2**31 - 1
"""The largest frame number, id and seqLength read (int32, as evaluators store them)."""
MAX_IMAGE_SIDE = 65535
"""Pixels: the largest imWidth / imHeight read (JPEG's limit)."""
MAX_SEQUENCE_FRAMES = 1_000_000
"""The longest seqLength read: 9 hours at 30 frames/s, where the longest MOT17, MOT20 and DanceTrack
sequences have 1,050, 3,315 and 2,400 frames. A typo beyond it (seqLength=2000000000) would otherwise track
empty frames for days when no image is read (a detections file without a recording)."""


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


def read_text(path: Path, what: str) -> str:
    """A text file's content; UTF-8 with or without a byte-order mark, else MotFormatError in one line."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise MotFormatError(f"{path}: cannot read {what} ({error.strerror or error})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        # error.object is the text after any byte-order mark; offsets count within it.
        body, start = error.object, error.start
        line = body[:start].count(b"\n") + 1
        raise MotFormatError(
            f"{path}:{line}: {what} is not UTF-8 text (byte 0x{body[start]:02x} at offset {start})"
        ) from None


def read_seqinfo(path: Path) -> SequenceInfo:
    """Parse seqinfo.ini; missing, non-numeric, non-finite or out-of-range keys and a name that cannot
    name files raise MotFormatError."""
    text = read_text(path, "seqinfo.ini")
    # No interpolation: a '%' in a value is a character, as in the files MOTChallenge ships.
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read_string(text, source=str(path))
    except configparser.Error as error:
        raise MotFormatError(f"{path}: cannot read seqinfo.ini ({_one_line(error)})") from None
    if "Sequence" not in parser:
        raise MotFormatError(f"{path}: no [Sequence] section")
    section = parser["Sequence"]

    def number(key: str, kind: type, limit: float) -> int | float:
        if key not in section:
            raise MotFormatError(f"{path}: [Sequence] has no {key}")
        try:
            value = kind(section[key])
        except ValueError:
            raise MotFormatError(f"{path}: {key}={section[key]!r} is not a number") from None
        if not math.isfinite(value) or value <= 0:
            raise MotFormatError(f"{path}: {key}={section[key]!r} must be a positive finite number")
        if value > limit:
            raise MotFormatError(f"{path}: {key}={section[key]!r} is beyond {limit}")
        return value

    name = section.get("name", Path(path).resolve().parent.name)
    return SequenceInfo(
        name=check_sequence_name(name, str(path)),
        length=int(number("seqLength", int, MAX_SEQUENCE_FRAMES)),
        width=int(number("imWidth", int, MAX_IMAGE_SIDE)),
        height=int(number("imHeight", int, MAX_IMAGE_SIDE)),
        frame_rate=float(number("frameRate", float, math.inf)),
        image_dir=section.get("imDir", "img1"),
        image_ext=section.get("imExt", ".jpg"),
    )


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())


def _parse_rows(path: Path, min_columns: int, what: str) -> list[tuple[int, list[float]]]:
    """(line number, values) of every non-blank line; comma or whitespace separated."""
    rows = []
    text = read_text(path, f"{what} file")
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
    if value > MAX_INTEGER:
        raise MotFormatError(f"{path}:{number}: frame {value:g} is beyond {MAX_INTEGER}")
    return int(value)


def _identity(path: Path, number: int, value: float, what: str) -> int:
    if value != int(value):
        raise MotFormatError(f"{path}:{number}: {what} {value:g} is not an integer")
    if abs(value) > MAX_INTEGER:
        raise MotFormatError(f"{path}:{number}: {what} {value:g} is beyond ±{MAX_INTEGER}")
    return int(value)


def _check_box(path: Path, number: int, box: list[float]) -> None:
    if max(abs(v) for v in box) > MAX_COORDINATE:
        x, y, w, h = box
        raise MotFormatError(
            f"{path}:{number}: box x={x:g} y={y:g} w={w:g} h={h:g} cannot be real: a value is beyond "
            f"±{MAX_COORDINATE:g} px"
        )


def _check_size(path: Path, number: int, w: float, h: float) -> None:
    if w <= 0 or h <= 0:
        raise MotFormatError(f"{path}:{number}: box width {w:g} and height {h:g} must be positive")


def _warn_repeated_rows(path: Path, rows: list[tuple[int, list[float]]]) -> None:
    """One InputWarning when rows repeat an earlier row value for value, naming the first and how many."""
    first_line: dict[tuple[float, ...], int] = {}
    repeats = []
    for number, values in rows:
        earlier = first_line.setdefault(tuple(values), number)
        if earlier != number:
            repeats.append((number, earlier))
    if repeats:
        number, earlier = repeats[0]
        warnings.warn(
            f"{path}:{number}: repeats line {earlier} exactly ({len(repeats)} repeated rows in the file); "
            "each is tracked as a detection of its own",
            InputWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class Detections:
    """Detections of a sequence: per frame an (N, 5) array x1, y1, x2, y2, score, in file row order."""

    by_frame: dict[int, np.ndarray]
    source: Path
    lines: dict[int, np.ndarray] | None = None
    """Per frame the 1-based file line of each row, for error messages."""

    def frame(self, index: int) -> np.ndarray:
        return self.by_frame.get(index, np.empty((0, 5)))

    @property
    def last_frame(self) -> int:
        return max(self.by_frame, default=0)

    @property
    def count(self) -> int:
        return sum(a.shape[0] for a in self.by_frame.values())

    def check_in_image(self, width: int, height: int) -> None:
        """MotFormatError naming the first file line whose box cannot be real in a width x height image
        (see tracker.io.box_limits)."""
        for frame in sorted(self.by_frame):
            outside = np.flatnonzero(outside_image(self.by_frame[frame][:, :4], width, height))
            if outside.size:
                row = int(outside[0])
                line = f":{int(self.lines[frame][row])}" if self.lines is not None else ""
                x1, y1, x2, y2 = self.by_frame[frame][row, :4].tolist()
                raise MotFormatError(
                    f"{self.source}{line}: box x={x1:g} y={y1:g} w={x2 - x1:g} h={y2 - y1:g} in frame "
                    f"{frame} cannot be real: {image_limit(width, height)}"
                )

    def beyond(self, length: int) -> str | None:
        """A one-line note on the detections in frames after `length` (which a run never reaches), or None."""
        frames = [f for f in self.by_frame if f > length]
        if not frames:
            return None
        count = sum(self.by_frame[f].shape[0] for f in frames)
        return (
            f"{self.source}: {count} detections in frames {min(frames)}..{max(frames)} are beyond the "
            f"sequence's {length} frames and are not used"
        )


DETECTION_COLUMNS = (7, 10)
"""A det file's columns: frame, id, x, y, w, h, score (7), and MOTChallenge's world x, y, z (10). No other
count is read: 5 could be frame, x, y, w, h or a frame, id, x, y, w that lost its last column, which
reads as boxes of the wrong size (TUD-Campus: HOTA 2.1), and 6 or 11 is not a det file either."""


def read_detections(path: Path) -> Detections:
    """Read a MOT det file of DETECTION_COLUMNS columns. Widths and heights must be positive.

    InputWarnings, in one line each: a file without any detection (every frame is then tracked empty),
    and rows that repeat an earlier row exactly (each is tracked as a detection of its own, a second
    track on the same person: TUD-Campus's detections twice over drop HOTA from 49.9 to 33.2)."""
    path = Path(path)
    rows = _parse_rows(path, 5, "detection")
    frames: dict[int, list[list[float]]] = {}
    lines: dict[int, list[int]] = {}
    for number, values in rows:
        if len(values) not in DETECTION_COLUMNS:
            raise MotFormatError(
                f"{path}:{number}: detection line has {len(values)} columns; expected 7 (frame, id, x, y, w, "
                "h, score) or 10 (and world x, y, z)"
            )
        frame_value, _, x, y, w, h, score = values[:7]
        if not math.isfinite(score):
            raise MotFormatError(f"{path}:{number}: score is NaN or infinite")
        _check_size(path, number, w, h)
        _check_box(path, number, [x, y, w, h])
        frame = _frame_number(path, number, frame_value)
        frames.setdefault(frame, []).append([x, y, x + w, y + h, score])
        lines.setdefault(frame, []).append(number)
    if not rows:
        warnings.warn(
            f"{path}: no detections at all; every frame is tracked empty", InputWarning, stacklevel=2
        )
    _warn_repeated_rows(path, rows)
    return Detections(
        {f: np.array(v, dtype=np.float64) for f, v in frames.items()},
        path,
        {f: np.array(v, dtype=np.int64) for f, v in lines.items()},
    )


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
        ids.append(_identity(path, number, values[1], "id"))
        _check_size(path, number, values[4], values[5])
        _check_box(path, number, values[2:6])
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
        ids.append(_identity(path, number, values[1], "track id"))
        _check_size(path, number, values[4], values[5])
        _check_box(path, number, values[2:6])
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
    """MOT results text: `frame,id,x,y,w,h,1,-1,-1,-1` per (frame, track id, x1 y1 x2 y2) row, 6 decimals.

    A non-finite box raises InputError naming frame and track: such a row would poison every evaluation
    of the file, and it only comes from an input value out of range."""
    lines = []
    for frame, track_id, box in rows:
        x1, y1, x2, y2 = (float(v) for v in box[:4])
        w, h = x2 - x1, y2 - y1
        if not all(math.isfinite(v) for v in (x1, y1, w, h)):
            raise InputError(
                f"frame {frame}, track {track_id}: the tracker's box ({x1:g}, {y1:g}, {w:g}, {h:g}) is not "
                "finite (an input value is out of range); no results file written"
            )
        lines.append(f"{frame},{track_id},{x1:.6f},{y1:.6f},{w:.6f},{h:.6f},1,-1,-1,-1\n")
    return "".join(lines)


def write_atomic(path: Path, text: str) -> None:
    """Write text to path atomically (see tracker.io.atomic)."""
    with atomic_file(path, text=True) as out:
        out.write(text)
