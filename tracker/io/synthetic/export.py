"""Export a synthetic sequence as a MOTChallenge folder, with depth maps, instance masks and the camera.

The layout is documented in README (below), which is written into every exported folder. Everything is
written into a staging folder beside DIR/NAME and renamed into place at the end, so an interrupted
export leaves nothing half-written (and the next export removes a killed one's staging folder).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from tracker.errors import InputError
from tracker.io.atomic import remove_stale_temporaries, staging_folder
from tracker.io.synthetic.sequence import SyntheticSequence

README = """\
Synthetic GRASPTrack Viewer scenario "{name}" (seed {seed}): {length} frames, {width}x{height}, {fps:g} fps.

Layout (MOTChallenge plus depth, masks and camera):
  seqinfo.ini          [Sequence] name, imDir, frameRate, seqLength, imWidth, imHeight, imExt
  img1/000001.jpg ...  RGB frames, JPEG quality 95
  gt/gt.txt            frame,id,x,y,w,h,consider,class,visibility (MOT17 columns): full-extent (amodal)
                       boxes, consider 1, class 1 (pedestrian), visibility = visible pixels / pixels the
                       person would cover unoccluded and uncropped; people whose box touches the image
  det/det.txt          frame,-1,x,y,w,h,score,-1,-1,-1: detections made from the ground truth with box
                       jitter, misses that rise with occlusion, false positives and a score model
  depth/000001.png ... 16-bit PNG, metric depth in millimetres (camera-frame z, not ray length);
                       0 = no depth (sky, or 65.535 m and beyond)
  masks/000001.png ... 16-bit PNG instance ids: the GT id of the person seen at each pixel, 0 = background
  camera.txt           UCMCTrack camera file: RotationMatrices (world to camera), TranslationVectors
                       (millimetres), IntrinsicMatrix; world = ground plane z = 0, camera at
                       {camera_height:g} m, pitched down {pitch:g} degrees

Pixel coordinates: pixel (column c, row r) covers [c, c+1) x [r, r+1) and its centre is (c+0.5, r+0.5);
boxes use these continuous coordinates directly (no +1 offset). Intrinsics fx={fx:g} fy={fy:g} cx={cx:g}
cy={cy:g}; depth back-projects as x = (c + 0.5 - cx) z / fx, y = (r + 0.5 - cy) z / fy.
"""


def _mot_rows(frame: int, ids: list[int], boxes: np.ndarray, tails: list[str]) -> list[str]:
    """MOT text rows `frame,id,x,y,w,h,<tail>` from x1, y1, x2, y2 boxes."""
    return [
        f"{frame},{identity},{x1:.3f},{y1:.3f},{x2 - x1:.3f},{y2 - y1:.3f},{tail}\n"
        for identity, (x1, y1, x2, y2), tail in zip(ids, boxes[:, :4].tolist(), tails, strict=True)
    ]


def _camera_file(sequence: SyntheticSequence) -> str:
    rig = sequence.scene.rig
    rotation = rig.rotation
    translation_mm = -rotation @ rig.centre * 1000.0
    camera = rig.camera
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in rotation)
    return (
        f"RotationMatrices\n{rows}\n\nTranslationVectors\n{' '.join(f'{v:.3f}' for v in translation_mm)}\n\n"
        f"IntrinsicMatrix\n{camera.fx:g} 0 {camera.cx:g}\n0 {camera.fy:g} {camera.cy:g}\n0 0 1\n"
    )


def _write_png16(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image.astype(np.uint16)):
        raise OSError(f"cannot write {path}")


def depth_to_millimetres(depth: np.ndarray) -> np.ndarray:
    """Metric depth (metres, NaN invalid) as uint16 millimetres with 0 for invalid or out of range."""
    millimetres = np.rint(np.where(np.isfinite(depth), depth, 0.0) * 1000.0)
    return np.where((millimetres > 0) & (millimetres < 65536), millimetres, 0).astype(np.uint16)


def export_mot_folder(
    sequence: SyntheticSequence,
    directory: Path,
    overwrite: bool = False,
    on_frame: Callable[[int], None] | None = None,
) -> Path:
    """Write the sequence to directory/NAME (see the module docstring); returns that folder.

    An existing folder is an error unless overwrite, which replaces it only once the new one is complete.
    on_frame(frame) is called after each frame is written (for progress bars).
    """
    info = sequence.info
    directory = Path(directory)
    target = directory / info.name
    if target.exists() and not overwrite:
        raise InputError(f"{target} already exists (pass --overwrite to replace it)")
    remove_stale_temporaries(directory)  # staging folders of an export that was killed
    with staging_folder(target) as staging:
        _write_folder(sequence, staging, on_frame)
    return target


def _write_folder(sequence: SyntheticSequence, root: Path, on_frame: Callable[[int], None] | None) -> None:
    info = sequence.info
    for sub in ("img1", "gt", "det", "depth", "masks"):
        (root / sub).mkdir()
    gt_lines: list[str] = []
    det_lines: list[str] = []
    for frame in range(1, info.length + 1):
        rendered = sequence.frame(frame)
        name = f"{frame:06d}"
        assert rendered.image is not None
        if not cv2.imwrite(
            str(root / "img1" / f"{name}.jpg"), rendered.image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95]
        ):
            raise OSError(f"cannot write {root / 'img1' / name}.jpg")
        _write_png16(root / "depth" / f"{name}.png", depth_to_millimetres(rendered.depth))
        _write_png16(root / "masks" / f"{name}.png", rendered.instance_ids)
        annotations = rendered.annotations
        gt_tails = [f"1,1,{v:.5f}" for v in annotations.visibility.tolist()]
        gt_lines += _mot_rows(frame, annotations.ids.tolist(), annotations.boxes, gt_tails)
        detections = sequence.detections(frame)
        det_tails = [f"{s:.4f},-1,-1,-1" for s in detections[:, 4].tolist()]
        det_lines += _mot_rows(frame, [-1] * len(det_tails), detections, det_tails)
        if on_frame is not None:
            on_frame(frame)
    (root / "gt" / "gt.txt").write_text("".join(gt_lines), encoding="utf-8")
    (root / "det" / "det.txt").write_text("".join(det_lines), encoding="utf-8")
    (root / "seqinfo.ini").write_text(
        "[Sequence]\n"
        f"name={info.name}\nimDir={info.image_dir}\nframeRate={info.frame_rate:g}\nseqLength={info.length}\n"
        f"imWidth={info.width}\nimHeight={info.height}\nimExt={info.image_ext}\n",
        encoding="utf-8",
    )
    (root / "camera.txt").write_text(_camera_file(sequence), encoding="utf-8")
    rig, camera = sequence.scene.rig, sequence.camera
    (root / "README.txt").write_text(
        README.format(
            name=info.name,
            seed=sequence.seed,
            length=info.length,
            width=info.width,
            height=info.height,
            fps=info.frame_rate,
            camera_height=rig.height_m,
            pitch=rig.pitch_deg,
            fx=camera.fx,
            fy=camera.fy,
            cx=camera.cx,
            cy=camera.cy,
        ),
        encoding="utf-8",
    )
