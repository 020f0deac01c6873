"""Camera sources (`--camera`): where the pinhole intrinsics of a sequence come from.

- "ucmc": a UCMCTrack camera file (RotationMatrices, TranslationVectors in millimetres, IntrinsicMatrix;
  see ../shared/data/ucmc_cam_para/README.md). Hand-tuned estimates, good enough for ground-plane work.
- "explicit": fx, fy, cx, cy given by the user.
- "fov": square pixels, principal point at the image centre, focal length from a horizontal field of
  view (default 60 degrees, `Camera.from_fov`'s default; f = max(W, H) would be 53 degrees on a wide
  image). An assumption, not a calibration.
- "sequence": the sequence's own camera (synthetic scenes, camera files found beside a sequence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.io.sequence import Sequence

DEFAULT_HORIZONTAL_FOV_DEG = 60.0
FOV_RANGE_DEG = (1.0, 179.0)
"""The horizontal fields of view an assumed camera may have, ends excluded: beyond them the focal length
is below a pixel or beyond a million pixels."""


def fov_range_error(horizontal_fov_deg: float) -> str | None:
    """Why a field of view cannot be assumed (one phrase), or None when it can."""
    low, high = FOV_RANGE_DEG
    if math.isfinite(horizontal_fov_deg) and low < horizontal_fov_deg < high:
        return None
    return f"a horizontal field of view must lie between {low:g} and {high:g} degrees, ends excluded"


# The files print rotations to 5 decimals, so R^T R is the identity only to about 1e-4.
ROTATION_TOLERANCE = 1e-3
_SECTIONS = (("RotationMatrices", 3, 3), ("TranslationVectors", 1, 3), ("IntrinsicMatrix", 3, 3))


@dataclass(frozen=True)
class UcmcCamera:
    """A UCMCTrack camera: world (ground plane z = 0) to camera extrinsics and the intrinsics.

    A world point X maps to camera coordinates R X + t (OpenCV axes: x right, y down, z forward).
    """

    rotation: np.ndarray
    """(3, 3) world-to-camera rotation R."""
    translation_m: np.ndarray
    """(3,) world-to-camera translation t in metres (the file's millimetres / 1000)."""
    intrinsics: Camera
    source: Path

    @property
    def centre_m(self) -> np.ndarray:
        """Camera centre in world metres, C = -R^T t; its z is the height above the ground."""
        return -self.rotation.T @ self.translation_m


def _numbers(path: Path, number: int, line: str, count: int) -> list[float]:
    fields = line.split()
    if len(fields) != count:
        raise InputError(f"{path}:{number}: expected {count} numbers, found {len(fields)}: {line.strip()!r}")
    try:
        values = [float(field) for field in fields]
    except ValueError:
        raise InputError(f"{path}:{number}: not a number in {line.strip()!r}") from None
    if not np.isfinite(values).all():
        raise InputError(f"{path}:{number}: NaN or infinite value in {line.strip()!r}")
    return values


def read_ucmc_camera(path: Path) -> UcmcCamera:
    """Parse a UCMCTrack camera file strictly: the three sections in order, each header followed by its
    rows of numbers (blank lines are ignored). Any deviation, a non-rotation matrix, or an
    intrinsic matrix with skew or another last row raises InputError naming the file and line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read camera file ({error})") from None
    lines = [(number, line) for number, line in enumerate(text.splitlines(), start=1) if line.strip()]
    blocks: dict[str, np.ndarray] = {}
    header_lines: dict[str, int] = {}
    position = 0
    for header, rows, columns in _SECTIONS:
        if position >= len(lines):
            raise InputError(f"{path}: camera file ends before the {header} section")
        number, line = lines[position]
        if line.strip() != header:
            raise InputError(f"{path}:{number}: expected the {header} header, found {line.strip()!r}")
        if position + rows >= len(lines):
            raise InputError(f"{path}: camera file ends inside the {header} section (needs {rows} rows)")
        header_lines[header] = number
        values = [_numbers(path, *lines[position + 1 + row], columns) for row in range(rows)]
        blocks[header] = np.array(values, dtype=np.float64)
        position += 1 + rows
    if position < len(lines):
        number, line = lines[position]
        raise InputError(f"{path}:{number}: unexpected text after the IntrinsicMatrix: {line.strip()!r}")

    rotation = blocks["RotationMatrices"]
    line = header_lines["RotationMatrices"]
    if (
        not np.allclose(rotation.T @ rotation, np.eye(3), atol=ROTATION_TOLERANCE)
        or np.linalg.det(rotation) < 0
    ):
        raise InputError(f"{path}:{line}: RotationMatrices is not a rotation (R^T R != I or det R < 0)")
    k = blocks["IntrinsicMatrix"]
    line = header_lines["IntrinsicMatrix"]
    if k[0, 1] != 0 or k[1, 0] != 0 or not np.array_equal(k[2], [0.0, 0.0, 1.0]):
        raise InputError(
            f"{path}:{line}: IntrinsicMatrix must be [fx 0 cx; 0 fy cy; 0 0 1], got {k.tolist()}"
        )
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise InputError(
            f"{path}:{line}: IntrinsicMatrix focal lengths must be positive, got {k[0, 0]}, {k[1, 1]}"
        )
    return UcmcCamera(
        rotation=rotation,
        translation_m=blocks["TranslationVectors"][0] / 1000.0,
        intrinsics=Camera(fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]), cy=float(k[1, 2])),
        source=path,
    )


def _check_fits(camera: Camera, info: SequenceInfo, what: str) -> Camera:
    """A principal point outside the image means intrinsics for another video: refuse them."""
    if not (0.0 <= camera.cx <= info.width and 0.0 <= camera.cy <= info.height):
        raise InputError(
            f"{what}: principal point ({camera.cx:g}, {camera.cy:g}) lies outside the "
            f"{info.width}x{info.height} image of {info.name}"
        )
    return camera


def _camera_values(camera: Camera) -> dict[str, float]:
    return {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy}


class UcmcCameraSource:
    """Intrinsics (and, for the ground-plane depth prior, extrinsics) from a UCMCTrack camera file."""

    def __init__(self, path: Path) -> None:
        self.ucmc = read_ucmc_camera(path)

    def describe(self) -> dict[str, Any]:
        return {"kind": "ucmc", "path": str(self.ucmc.source), **_camera_values(self.ucmc.intrinsics)}

    def camera(self, info: SequenceInfo) -> Camera:
        return _check_fits(self.ucmc.intrinsics, info, str(self.ucmc.source))


class ExplicitCamera:
    """Intrinsics given as numbers (pixels)."""

    def __init__(self, fx: float, fy: float, cx: float, cy: float) -> None:
        try:
            self.intrinsics = Camera(fx=fx, fy=fy, cx=cx, cy=cy)
        except ValueError as error:
            raise InputError(str(error)) from None

    def describe(self) -> dict[str, Any]:
        return {"kind": "explicit", **_camera_values(self.intrinsics)}

    def camera(self, info: SequenceInfo) -> Camera:
        return _check_fits(self.intrinsics, info, "explicit camera")


class FovCamera:
    """An assumed camera: horizontal field of view in degrees, square pixels, centred principal point.

    assumed: True when nobody chose it (no camera file, intrinsics or sequence camera was there to use),
        so that the run can say which field of view it assumed.
    """

    def __init__(
        self, horizontal_fov_deg: float = DEFAULT_HORIZONTAL_FOV_DEG, *, assumed: bool = False
    ) -> None:
        problem = fov_range_error(horizontal_fov_deg)
        if problem is not None:
            raise InputError(f"field of view {horizontal_fov_deg:g}: {problem}")
        self.horizontal_fov_deg = float(horizontal_fov_deg)
        self.assumed = assumed

    def describe(self) -> dict[str, Any]:
        return {"kind": "fov", "horizontal_fov_deg": self.horizontal_fov_deg}

    def camera(self, info: SequenceInfo) -> Camera:
        return Camera.from_fov(info.width, info.height, self.horizontal_fov_deg)


class SequenceCamera:
    """The camera the sequence itself knows; InputError when it knows none."""

    def __init__(self, sequence: Sequence) -> None:
        self.sequence = sequence

    def _known(self) -> Camera:
        camera = self.sequence.camera
        if camera is None:
            raise InputError(
                f"{self.sequence.source}: the sequence has no camera of its own; "
                "choose another camera source (a UCMCTrack file, explicit fx fy cx cy, or a field of view)"
            )
        return camera

    def describe(self) -> dict[str, Any]:
        return {"kind": "sequence", "source": self.sequence.source, **_camera_values(self._known())}

    def camera(self, info: SequenceInfo) -> Camera:
        return _check_fits(self._known(), info, self.sequence.source)
