"""The perception cache against damage and change (issue 12): a damaged chunk is recomputed and
rewritten with one warning; frames whose images changed in place are recomputed, and said; a sequence
name never takes a cache folder outside the root; an unwritable cache is one line."""

from __future__ import annotations

import os
import re
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tests.helpers.shared_data import MOT15
from tracker.errors import InputError, InputWarning
from tracker.io.mot_sequence import MotSequence
from tracker.io.sequence import FrameContext
from tracker.perception.cache import PerceptionCache
from tracker.perception.pipeline import Perception

LENGTH = 20
WIDTH, HEIGHT = 32, 24


class BrightnessDetector:
    """A detector that reads the image: one box whose score is the frame's mean brightness."""

    cheap = False

    def __init__(self) -> None:
        self.frames: list[int] = []

    def describe(self) -> dict[str, Any]:
        return {"kind": "brightness"}

    def check_sequence(self, info: object) -> None:
        """Any sequence."""

    def detect(self, frame: FrameContext) -> np.ndarray:
        self.frames.append(frame.index)
        return np.array([[2.0, 2.0, 12.0, 20.0, float(frame.image.mean()) / 255]])


class BrightnessDepth:
    unit = "m"
    uses_detections = False

    def __init__(self) -> None:
        self.frames: list[int] = []

    def describe(self) -> dict[str, Any]:
        return {"kind": "brightness-depth"}

    def estimate(self, frame: FrameContext, detections: np.ndarray) -> np.ndarray:
        self.frames.append(frame.index)
        return np.full((HEIGHT, WIDTH), 1.0 + frame.image.mean() / 255, np.float32)


def write_image(folder: Path, frame: int, value: int) -> None:
    cv2.imwrite(str(folder / "img1" / f"{frame:06d}.png"), np.full((HEIGHT, WIDTH, 3), value, np.uint8))


@pytest.fixture
def sequence(tmp_path: Path) -> Path:
    folder = tmp_path / "seq"
    (folder / "img1").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(
        f"[Sequence]\nname=Stadt\nimDir=img1\nframeRate=25\nseqLength={LENGTH}\n"
        f"imWidth={WIDTH}\nimHeight={HEIGHT}\nimExt=.png\n"
    )
    for frame in range(1, LENGTH + 1):
        write_image(folder, frame, 10 * frame)
    return folder


def run(folder: Path, root: Path) -> tuple[list[Any], BrightnessDetector, BrightnessDepth]:
    detector, depth = BrightnessDetector(), BrightnessDepth()
    perception = Perception(detector, depth, cache=PerceptionCache(root))
    values = [(f.detections.copy(), f.depth.copy()) for f in perception.frames(MotSequence(folder))]
    return values, detector, depth


def corrupt_garbage(chunk: Path) -> None:
    chunk.write_bytes(b"not an npz at all")


def corrupt_truncated(chunk: Path) -> None:
    data = chunk.read_bytes()
    chunk.write_bytes(data[: len(data) // 2])


def corrupt_crc(chunk: Path) -> None:
    """Store the members uncompressed, then flip one byte of the depth array: a bad CRC-32."""
    with zipfile.ZipFile(chunk) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    with zipfile.ZipFile(chunk, "w", zipfile.ZIP_STORED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    data = bytearray(chunk.read_bytes())
    position = data.index(b"\x93NUMPY", data.index(b"depth.npy")) + 200
    data[position] ^= 0xFF
    chunk.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (corrupt_garbage, "not a zip archive"),
        (corrupt_truncated, "BadZipFile"),
        (corrupt_crc, "Bad CRC-32"),
    ],
)
def test_a_damaged_chunk_is_recomputed_rewritten_and_said(
    sequence: Path, tmp_path: Path, damage, reason: str
) -> None:
    root = tmp_path / "cache"
    first, _, _ = run(sequence, root)
    (chunk,) = root.glob("*/depth-*/chunk-000009.npz")
    damage(chunk)
    with pytest.warns(InputWarning) as caught:
        again, detector, depth = run(sequence, root)
    (warning,) = caught
    assert str(warning.message).startswith(f"{chunk}: damaged cache chunk (")
    assert reason in str(warning.message)
    assert str(warning.message).endswith("); recomputing depth of frames 9..16")
    # Frames are perceived two at a time, so in no set order: which frames, not when.
    assert sorted(depth.frames) == list(range(9, 17)) and detector.frames == []
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(first, again, strict=True))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # rewritten: the next run reads it without a word
        _, _, depth = run(sequence, root)
    assert depth.frames == []


def test_frames_whose_images_changed_in_place_are_recomputed_and_named(
    sequence: Path, tmp_path: Path
) -> None:
    root = tmp_path / "cache"
    first, _, _ = run(sequence, root)
    replaced = sequence / "img1" / "000012.png"
    before = replaced.stat().st_mtime_ns
    write_image(sequence, 12, 255)  # a PNG of one colour: the same size as the one it replaces
    # The modification time is what tells the images apart, and the file system's clock may not have
    # moved since the first write (coarse clocks, or a busy machine): make it later, as any later edit is.
    os.utime(replaced, ns=(replaced.stat().st_atime_ns, before + 1_000_000_000))
    with pytest.warns(InputWarning) as caught:
        changed, detector, depth = run(sequence, root)
    assert [str(w.message) for w in caught] == [
        f"{sequence}: images changed since they were cached (frames 12); recomputing detections, depth "
        "for them"
    ]
    # Detections are chunked by 256 frames, depth by 8: the chunks that hold frame 12.
    assert sorted(detector.frames) == list(range(1, LENGTH + 1))
    assert sorted(depth.frames) == list(range(9, 17))
    assert changed[11][0][0, 4] == pytest.approx(1.0) and first[11][0][0, 4] == pytest.approx(120 / 255)
    assert changed[11][1][0, 0] == pytest.approx(2.0, abs=1e-3)
    for unchanged in (0, 5, 16):
        assert np.array_equal(first[unchanged][0], changed[unchanged][0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, detector, depth = run(sequence, root)
    assert detector.frames == [] and depth.frames == []


def test_an_escaping_sequence_name_keeps_the_cache_folder_inside_the_root(tmp_path: Path) -> None:
    root = tmp_path / "cache"
    for name in ("../../ESCAPED", "/etc/passwd", "..", ".hidden", "a\\b"):
        cache = PerceptionCache(root).component({"name": name, "source": "x"}, "detections", {"d": 1})
        folder = cache.folder.resolve()
        assert folder.is_relative_to(root.resolve()) and folder.parent.parent == root.resolve()
        assert re.fullmatch(r"[A-Za-z0-9._-]+-[0-9a-f]{16}", folder.parent.name)
        assert not folder.parent.name.startswith(".")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


def test_an_unwritable_cache_is_one_line(tmp_path: Path) -> None:
    root = tmp_path / "not-a-folder"
    root.write_text("")
    with pytest.raises(InputError) as error:
        PerceptionCache(root).component({"name": "S"}, "detections", {"d": 1})
    message = str(error.value)
    assert message.startswith(f"{root}/S-") and "cannot write the perception cache (" in message
    assert "\n" not in message


@pytest.mark.shared
@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_fingerprinting_tud_stadtmitte() -> None:
    """The cache key's image check on the real sequence, and its cost (printed, not asserted: a timing
    bound would fail on a busy machine)."""
    sequence = MotSequence(MOT15 / "TUD-Stadtmitte")
    sequence.image_fingerprints()  # warm the file system's metadata cache
    runs = 20
    started = time.perf_counter()
    for _ in range(runs):
        fingerprints = sequence.image_fingerprints()
    per_frame = (time.perf_counter() - started) / runs / len(fingerprints)
    print(f"\nTUD-Stadtmitte image fingerprints: {1e6 * per_frame:.2f} us per frame")
    assert len(fingerprints) == 179 and "missing" not in fingerprints
    assert len(set(fingerprints)) > 1  # sizes differ from frame to frame


def test_one_folder_named_three_ways_shares_one_cache(
    sequence: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Absolute, relative to the working directory, through a link: the same images, the same cache."""
    root = tmp_path / "cache"
    first, _, _ = run(sequence, root)
    link = tmp_path / "link"
    link.symlink_to(sequence, target_is_directory=True)
    monkeypatch.chdir(sequence.parent)
    for named in (Path(sequence.name), link):
        again, detector, depth = run(named, root)
        assert detector.frames == [] and depth.frames == [], named
        assert all(np.array_equal(a[1], b[1]) for a, b in zip(first, again, strict=True))
    assert len(list(root.iterdir())) == 1
