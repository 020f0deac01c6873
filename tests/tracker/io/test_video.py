"""A video file as a sequence: size and length from the container, frames in order, errors named."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.cli import run_cli
from tests.helpers.shared_data import MODELS, MOT15
from tracker.errors import InputError
from tracker.io.sources import open_sequences
from tracker.io.video import VideoSequence


def write_video(path: Path, frames: list[np.ndarray], fps: float = 25.0) -> Path:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    for rgb in frames:
        writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def numbered_frames(count: int) -> list[np.ndarray]:
    """Frames whose brightness is their number, so a read-back frame says which one it is."""
    return [np.full((48, 64, 3), 20 * (i + 1), np.uint8) for i in range(count)]


def test_frames_come_back_in_order_with_random_access(tmp_path: Path) -> None:
    video = VideoSequence(write_video(tmp_path / "clip.avi", numbered_frames(10)))
    assert (video.info.length, video.info.width, video.info.height, video.info.frame_rate) == (
        10,
        64,
        48,
        25.0,
    )
    assert video.info.name == "clip" and video.ground_truth is None and video.camera is None
    brightness = [round(float(video.image(f).mean())) for f in (1, 2, 7, 3, 10)]
    assert brightness == pytest.approx([20, 40, 140, 60, 200], abs=3)
    with pytest.raises(InputError, match=r"frame 11 is outside 1\.\.10"):
        video.image(11)


def test_frames_asked_for_from_several_threads_at_once_are_the_right_frames(tmp_path: Path) -> None:
    """Frames perceived side by side read the one capture at once; each gets its own frame."""
    from concurrent.futures import ThreadPoolExecutor

    path = write_video(tmp_path / "clip.avi", numbered_frames(12))
    for _ in range(5):
        video = VideoSequence(path)
        with ThreadPoolExecutor(4) as pool:
            images = list(pool.map(video.image, range(1, 13)))
        brightness = [round(float(image.mean())) for image in images]
        assert brightness == pytest.approx([20 * f for f in range(1, 13)], abs=3)


def test_one_video_named_two_ways_has_one_cache_identity(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tracker.perception.pipeline import sequence_identity

    path = write_video(tmp_path / "clip.avi", numbered_frames(3))
    monkeypatch.chdir(tmp_path)
    relative, absolute = VideoSequence(Path("clip.avi")), VideoSequence(path)
    assert relative.source == "clip.avi"  # messages name it as the user did
    assert sequence_identity(relative) == sequence_identity(absolute)


def test_sources_open_videos_and_refuse_other_files(tmp_path: Path) -> None:
    path = write_video(tmp_path / "clip.avi", numbered_frames(3))
    assert isinstance(open_sequences(str(path))[0], VideoSequence)
    (tmp_path / "notes.txt").write_text("not a video")
    with pytest.raises(InputError, match="not a video file"):
        open_sequences(str(tmp_path / "notes.txt"))
    (tmp_path / "broken.mp4").write_bytes(b"\x00" * 100)
    with pytest.raises(InputError, match=r"broken\.mp4"):
        open_sequences(str(tmp_path / "broken.mp4"))


@pytest.mark.shared("models", "detector", "yolox_nano_416x416.onnx")
@pytest.mark.shared("mot15", "TUD-Campus")
def test_run_on_a_video_with_the_onnx_detector(capsys, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("GRASP_CACHE_DIR", str(tmp_path / "cache"))
    images = [
        cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)
        for p in sorted((MOT15 / "TUD-Campus" / "img1").glob("*.jpg"))[:12]
    ]
    video = write_video(tmp_path / "campus.avi", images)
    code, _, err = run_cli(
        capsys,
        "run",
        video,
        "--preset",
        "ocsort",
        "--detector",
        "yolox",
        "--detector-model",
        MODELS / "detector" / "yolox_nano_416x416.onnx",
        "--record",
        "light",
        "--out",
        tmp_path / "out",
        "--no-progress",
    )
    assert code == 0, err
    rows = (tmp_path / "out" / "campus.txt").read_text().splitlines()
    assert rows and {int(r.split(",")[0]) for r in rows} <= set(range(1, 13))
    assert (
        len(list((tmp_path / "out").glob("campus__ocsort__detector-yolox_*.rrd"))) == 1
    )  # the model digested
