"""Offline providers: det files, GrabCut and box masks, geometric depth priors, camera sources and
UCMCTrack camera files, precomputed depth / masks / embeddings, and their one-line errors."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.helpers.masks import box_pixels
from tests.helpers.shared_data import MOT15, SHARED_DATA
from tracker.errors import InputError
from tracker.geometry import Camera
from tracker.io.mot import SequenceInfo
from tracker.io.sequence import FrameContext
from tracker.masks import InstanceMask, box_pixel_bounds
from tracker.perception.box_masks import BoxMaskSegmenter
from tracker.perception.cache import PerceptionCache
from tracker.perception.depth_priors import (
    BoxHeightDepth,
    GroundPlaneDepth,
    ground_plane_depth_map,
    paint_boxes,
)
from tracker.perception.detection_file import DetectionFileDetector
from tracker.perception.grabcut import GrabCutSegmenter
from tracker.perception.intrinsics import (
    ExplicitCamera,
    FovCamera,
    SequenceCamera,
    UcmcCameraSource,
    read_ucmc_camera,
)
from tracker.perception.pipeline import Perception
from tracker.perception.precomputed import (
    PrecomputedDepth,
    PrecomputedEmbeddings,
    PrecomputedMasks,
    read_mask_npz,
    write_mask_npz,
)

UCMC_MOT17_02 = SHARED_DATA / "ucmc_cam_para" / "MOT17" / "MOT17-02-FRCNN.txt"


@dataclass
class StillSequence:
    """One image repeated for every frame; enough for a FrameContext."""

    still: np.ndarray
    camera: Camera | None = None
    source: str = "test"

    @property
    def info(self) -> SequenceInfo:
        return SequenceInfo("still", 100, self.still.shape[1], self.still.shape[0], 25.0)

    def image(self, frame: int) -> np.ndarray:
        return self.still

    def describe(self) -> dict[str, object]:
        return {}

    def image_fingerprints(self) -> None:
        return None


def frame_of(image: np.ndarray, index: int = 1, camera: Camera | None = None) -> FrameContext:
    return FrameContext(StillSequence(image, camera), index)


def blank(height: int = 240, width: int = 320) -> FrameContext:
    return frame_of(np.zeros((height, width, 3), np.uint8))


def figure_scene(scale: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A red person-like figure (head, torso, legs) on a noisy green background, and its true mask."""
    rng = np.random.default_rng(7)
    height, width = 240 * scale, 320 * scale
    image = np.clip(rng.normal((40, 130, 50), 10, (height, width, 3)), 0, 255).astype(np.uint8)
    truth = np.zeros((height, width), bool)
    s = scale
    truth[40 * s : 62 * s, 148 * s : 168 * s] = True  # head
    truth[62 * s : 140 * s, 135 * s : 181 * s] = True  # torso
    truth[140 * s : 210 * s, 138 * s : 155 * s] = True  # legs
    truth[140 * s : 210 * s, 161 * s : 178 * s] = True
    image[truth] = np.clip(rng.normal((190, 50, 60), 10, (int(truth.sum()), 3)), 0, 255).astype(np.uint8)
    return image, truth


def mask_iou(mask: InstanceMask, truth: np.ndarray) -> float:
    full = mask.to_full(truth.shape)
    return float((full & truth).sum() / (full | truth).sum())


# --- det files --------------------------------------------------------------------------------------------


def test_detection_file_variants_and_threshold(tmp_path: Path) -> None:
    ten = tmp_path / "det10.txt"
    ten.write_text(
        "1,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,50,60,10,20,0.2,-1,-1,-1\n3,-1,0,0,5,5,0.5,-1,-1,-1\n"
    )
    detector = DetectionFileDetector(ten, min_score=0.5)
    np.testing.assert_array_equal(detector.detect(blank()), [[10, 20, 40, 60, 0.9]])
    assert detector.detect(FrameContext(blank().sequence, 2)).shape == (0, 5)
    assert detector.detect(FrameContext(blank().sequence, 3)).shape == (1, 5)
    assert DetectionFileDetector(ten).detect(blank()).shape == (2, 5)
    description = detector.describe()
    assert (
        description["kind"] == "file" and description["min_score"] == 0.5 and len(description["sha256"]) == 64
    )


def test_malformed_det_line_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "det.txt"
    bad.write_text("1,-1,10,20,30,40,0.9\n2,-1,10,twenty,30,40,0.9\n")
    with pytest.raises(InputError, match=r"det\.txt:2: 'twenty' is not a number"):
        DetectionFileDetector(bad)


@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_public_tud_detections() -> None:
    detector = DetectionFileDetector(MOT15 / "TUD-Stadtmitte" / "det" / "det_sort_frcnn.txt", min_score=0.6)
    frame = FrameContext(StillSequence(np.zeros((480, 640, 3), np.uint8)), 1)
    dets = detector.detect(frame)
    assert len(dets) > 0 and (dets[:, 4] >= 0.6).all()


# --- masks ------------------------------------------------------------------------------------------------


def test_box_bounds_follow_pixel_centres() -> None:
    # Centres 0.5 .. 3.5 in x (an edge through a centre includes it), 1.5 and 2.5 in y.
    box = np.array([0.4, 0.6, 3.5, 2.5])
    assert box_pixel_bounds(box, (10, 10)) == (1, 3, 0, 4)
    rows, cols = box_pixels(box, (10, 10))
    assert (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1) == (1, 3, 0, 4)
    assert box_pixel_bounds(np.array([-5, -5, 20, 20]), (10, 8)) == (0, 10, 0, 8)
    _, _, col0, col1 = box_pixel_bounds(np.array([12, 0, 20, 5]), (10, 10))
    assert col1 <= col0


def test_box_masks_are_the_boxes() -> None:
    masks = BoxMaskSegmenter().segment(blank(20, 30), np.array([[2, 3, 7, 9], [25, 15, 40, 40]], float))
    assert (masks[0].x0, masks[0].y0, masks[0].bitmap.shape) == (2, 3, (6, 5))
    assert masks[0].bitmap.all() and masks[1].bitmap.shape == (5, 5)


def test_grabcut_separates_a_figure_from_the_background() -> None:
    image, truth = figure_scene()
    box = np.array([[128.0, 34.0, 188.0, 216.0]])
    segmenter = GrabCutSegmenter()
    mask = segmenter.segment(frame_of(image), box)[0]
    box_mask = InstanceMask.from_box(box[0], truth.shape)
    print(f"GrabCut mask IoU with the truth {mask_iou(mask, truth):.3f}, box {mask_iou(box_mask, truth):.3f}")
    assert mask_iou(mask, truth) > 0.7
    assert mask_iou(mask, truth) > mask_iou(box_mask, truth) + 0.1
    # The mask never leaves the box, and the same box gives the same mask whatever comes before it.
    assert mask.x0 >= 128 and mask.y0 >= 34 and mask.x0 + mask.bitmap.shape[1] <= 188
    again = segmenter.segment(frame_of(image), np.array([[10.0, 10, 60, 60], *box]))[1]
    np.testing.assert_array_equal(again.bitmap, mask.bitmap)


def test_grabcut_downscales_big_crops() -> None:
    image, truth = figure_scene(scale=3)
    box = np.array([[128.0, 34.0, 188.0, 216.0]]) * 3
    mask = GrabCutSegmenter(max_side_px=128).segment(frame_of(image), box)[0]
    full_resolution = GrabCutSegmenter(max_side_px=None).segment(frame_of(image), box)[0]
    assert mask_iou(mask, truth) > 0.7 and mask_iou(full_resolution, truth) > 0.7
    assert mask.bitmap.shape == full_resolution.bitmap.shape


def grabcut_boxes(width: int, height: int, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x0, y0 = rng.uniform(0, width - 40, count), rng.uniform(0, height - 90, count)
    return np.stack([x0, y0, x0 + rng.uniform(20, 40, count), y0 + rng.uniform(50, 90, count)], axis=1)


def assert_same_masks(first: list[InstanceMask], second: list[InstanceMask]) -> None:
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        assert (a.x0, a.y0) == (b.x0, b.y0)
        np.testing.assert_array_equal(a.bitmap, b.bitmap)


def test_grabcut_on_a_worker_pool_gives_the_masks_of_one_worker() -> None:
    image, _ = figure_scene()
    boxes = np.vstack([[[128.0, 34.0, 188.0, 216.0]], grabcut_boxes(320, 240, 11)])
    frame = frame_of(image)
    serial = GrabCutSegmenter(workers=1).segment(frame, boxes)
    assert_same_masks(GrabCutSegmenter(workers=4).segment(frame, boxes), serial)
    # In another order, the same masks in that order (no box depends on the ones before it).
    order = np.random.default_rng(1).permutation(len(boxes))
    assert_same_masks(GrabCutSegmenter(workers=3).segment(frame, boxes[order]), [serial[i] for i in order])


@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_grabcut_pool_matches_one_worker_on_real_frames() -> None:
    detector = DetectionFileDetector(MOT15 / "TUD-Stadtmitte" / "det" / "det_sort_frcnn.txt")
    for index in (1, 90):
        image = cv2.imread(str(MOT15 / "TUD-Stadtmitte" / "img1" / f"{index:06d}.jpg"))
        frame = frame_of(image, index)
        boxes = detector.detect(frame)[:, :4]
        serial = GrabCutSegmenter(workers=1).segment(frame, boxes)
        assert_same_masks(GrabCutSegmenter(workers=2).segment(frame, boxes), serial)


@pytest.mark.shared("mot15", "TUD-Stadtmitte")
def test_grabcut_masks_do_not_depend_on_opencvs_own_threads() -> None:
    """The segmenter turns OpenCV's threads off (the pool fills the cores): that must not change a mask."""
    detector = DetectionFileDetector(MOT15 / "TUD-Stadtmitte" / "det" / "det_sort_frcnn.txt")
    image = cv2.imread(str(MOT15 / "TUD-Stadtmitte" / "img1" / "000040.jpg"))
    frame = frame_of(image, 40)
    boxes = detector.detect(frame)[:, :4]
    segmenter = GrabCutSegmenter(workers=1)
    assert cv2.getNumThreads() == 1
    single = segmenter.segment(frame, boxes)
    cv2.setNumThreads(2)
    try:
        assert_same_masks(segmenter.segment(frame, boxes), single)
    finally:
        cv2.setNumThreads(1)


def test_grabcut_degenerate_boxes_fall_back() -> None:
    image, _ = figure_scene()
    frame = frame_of(image)
    segmenter = GrabCutSegmenter()
    tiny, whole, outside, corner = segmenter.segment(
        frame,
        np.array([[10, 10, 15, 40], [-5, -5, 330, 250], [400, 10, 450, 90], [300, 200, 340, 260]], float),
    )
    assert tiny.bitmap.shape == (30, 5) and tiny.bitmap.all()  # too thin for GrabCut: the box
    assert whole.bitmap.shape == (240, 320) and whole.bitmap.all()  # no background left: the box
    assert outside.area == 0  # nothing of it in the image
    assert corner.x0 >= 300 and corner.y0 >= 200 and corner.bitmap.shape[0] <= 40  # clipped at the border
    assert segmenter.segment(frame, np.empty((0, 4))) == []


# --- depth priors -----------------------------------------------------------------------------------------


def test_box_height_prior_by_hand() -> None:
    prior = BoxHeightDepth(ExplicitCamera(fx=900.0, fy=1000.0, cx=160.0, cy=120.0))
    dets = np.array([[10, 10, 50, 210, 0.9], [40, 100, 80, 200, 0.8]])  # 200 px and 100 px tall
    depth = prior.estimate(blank(), dets)
    assert depth.dtype == np.float32 and depth.shape == (240, 320) and prior.unit == "m"
    # 1000 px * 1.7 m / 200 px = 8.5 m; 1000 * 1.7 / 100 = 17 m.
    assert depth[50, 20] == pytest.approx(8.5)
    assert depth[150, 70] == pytest.approx(17.0)
    assert depth[150, 45] == pytest.approx(8.5)  # overlap: the nearer box wins
    assert np.isnan(depth[230, 300]) and np.isnan(depth[5, 5])
    tall = BoxHeightDepth(ExplicitCamera(1000.0, 1000.0, 160.0, 120.0), person_height_m=1.9)
    assert tall.estimate(blank(), dets)[50, 20] == pytest.approx(9.5)
    assert "not a measurement" in prior.describe()["what"] and prior.describe()["person_height_m"] == 1.7
    assert np.isnan(prior.estimate(blank(), np.empty((0, 5)))).all()


def test_a_box_prior_is_cached_per_detector(tmp_path: Path) -> None:
    """Through the library alone (no CLI): a box-height map depends on the detections, so a second
    detector's run on the same cache gets its own maps, not the first detector's."""
    sequence = StillSequence(np.zeros((240, 320, 3), np.uint8))
    camera = ExplicitCamera(1000.0, 1000.0, 160.0, 120.0)
    cache = PerceptionCache(tmp_path / "cache")
    maps = {}
    for name, height in (("tall", 200), ("short", 100)):
        det_file = tmp_path / f"{name}.txt"
        det_file.write_text("".join(f"{f},-1,10,10,40,{height},0.9,-1,-1,-1\n" for f in (1, 2)))
        perception = Perception(DetectionFileDetector(det_file), BoxHeightDepth(camera), cache=cache)
        maps[name] = [frame.depth for frame in perception.frames(sequence, last=2)]
        assert perception.stats["depth"].computed == 2 and perception.stats["depth"].cached == 0
    # 1000 px * 1.7 m / 200 px and / 100 px
    assert maps["tall"][0][50, 20] == pytest.approx(8.5, abs=1e-3)
    assert maps["short"][0][50, 20] == pytest.approx(17.0, abs=1e-3)


def test_painting_order_is_by_depth_not_by_row() -> None:
    boxes = np.array([[0, 0, 10, 10], [5, 5, 15, 15]], float)
    depth = paint_boxes((20, 20), boxes, np.array([3.0, 7.0]))
    assert depth[7, 7] == 3.0 and depth[12, 12] == 7.0
    depth = paint_boxes((20, 20), boxes, np.array([9.0, np.nan]))
    assert depth[7, 7] == 9.0 and np.isnan(depth[12, 12])


def write_level_camera(path: Path, height_mm: float = 2000.0) -> Path:
    """A camera 2 m above the ground looking horizontally along world +y (world z up): camera x = world
    x, camera y (down) = -world z, camera z = world y; t = -R C = (0, 2000, 0) mm; f 500, centre 320, 240."""
    path.write_text(
        "RotationMatrices\n1 0 0\n0 0 -1\n0 1 0\n\n"
        f"TranslationVectors\n0 {height_mm:g} 0\n\n"
        "IntrinsicMatrix\n500 0 320\n0 500 240\n0 0 1\n"
    )
    return path


def test_ground_plane_depth_by_hand(tmp_path: Path) -> None:
    camera = read_ucmc_camera(write_level_camera(tmp_path / "level.txt"))
    assert (
        GroundPlaneDepth.from_file(tmp_path / "level.txt").describe() == GroundPlaneDepth(camera).describe()
    )
    np.testing.assert_allclose(camera.centre_m, [0.0, 0.0, 2.0])
    prior = GroundPlaneDepth(camera)
    # The foot 100 px below the horizon: the ray drops 100 / 500 = 0.2 m per metre, meeting the ground
    # 2 m down at 10 m. A foot above the horizon never meets it.
    dets = np.array([[300, 200, 340, 340, 0.9], [10, 50, 30, 200, 0.5]])
    depth = prior.estimate(blank(480, 640), dets)
    assert depth[300, 320] == pytest.approx(10.0)
    assert np.isnan(depth[100, 20]) and np.isnan(depth[400, 600])
    ground = ground_plane_depth_map(camera, (480, 640))
    assert ground[339, 0] == pytest.approx(2.0 * 500.0 / (339.5 - 240.0), rel=1e-6)
    assert np.isnan(ground[:240]).all() and np.isfinite(ground[240:]).all()
    painted = GroundPlaneDepth(camera, paint_ground=True).estimate(blank(480, 640), dets)
    assert painted[300, 320] == pytest.approx(10.0) and painted[400, 600] == ground[400, 600]
    assert "not a measurement" in prior.describe()["what"]


# --- cameras ----------------------------------------------------------------------------------------------


@pytest.mark.shared("ucmc_cam_para", "MOT17", "MOT17-02-FRCNN.txt")
def test_ucmc_camera_file_mot17_02() -> None:
    camera = read_ucmc_camera(UCMC_MOT17_02)
    assert camera.intrinsics == Camera(1300.0, 1300.0, 960.0, 540.0)
    rotation = np.array(
        [[0.13917, -0.99027, 0.0], [-0.06908, -0.00971, -0.99756], [0.98786, 0.13883, -0.06976]]
    )
    np.testing.assert_array_equal(camera.rotation, rotation)
    np.testing.assert_allclose(camera.translation_m, [0.0, 1.310, 6.097])
    centre = -rotation.T @ np.array([0.0, 1310.0, 6097.0]) / 1000.0
    np.testing.assert_allclose(camera.centre_m, centre)
    assert camera.centre_m[2] == pytest.approx(1.732, abs=1e-3)  # the camera is about 1.73 m up
    source = UcmcCameraSource(UCMC_MOT17_02)
    mot17 = SequenceInfo("MOT17-02", 600, 1920, 1080, 30.0)
    assert source.camera(mot17) == camera.intrinsics
    with pytest.raises(InputError, match=r"principal point .* outside the 640x480 image"):
        source.camera(SequenceInfo("small", 10, 640, 480, 25.0))


GOOD_ROTATION = "RotationMatrices\n1 0 0\n0 1 0\n0 0 1\n"
GOOD_REST = "TranslationVectors\n0 0 0\nIntrinsicMatrix\n9 0 1\n0 9 1\n0 0 1\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("Rotation\n1 0 0\n", r":1: expected the RotationMatrices header"),
        ("RotationMatrices\n1 0 0\n0 1\n0 0 1\n", r":3: expected 3 numbers, found 2"),
        ("RotationMatrices\n1 0 0\n0 1 x\n0 0 1\n", r":3: not a number"),
        (GOOD_ROTATION, "ends before the TranslationVectors"),
        ("RotationMatrices\n1 0 0\n0 1 0\n", "ends inside the RotationMatrices"),
        ("RotationMatrices\n1 0 0\n0 2 0\n0 0 1\n" + GOOD_REST, r":1: RotationMatrices is not a rotation"),
        (GOOD_ROTATION + GOOD_REST.replace("9 0 1", "9 1 1"), r":7: IntrinsicMatrix must be"),
        (GOOD_ROTATION + GOOD_REST + "5\n", r":11: unexpected text"),
        (GOOD_ROTATION + GOOD_REST.replace("0 0 0", "0 nan 0"), r":6: NaN or infinite"),
    ],
)
def test_malformed_camera_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "cam.txt"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as error:
        read_ucmc_camera(path)
    assert str(error.value).startswith(str(path)) and "\n" not in str(error.value)


def test_unreadable_camera_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"missing\.txt: cannot read camera file"):
        UcmcCameraSource(tmp_path / "missing.txt")
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="cannot read camera file"):
        read_ucmc_camera(binary)


def test_camera_sources() -> None:
    info = SequenceInfo("seq", 10, 640, 480, 25.0)
    fov = FovCamera().camera(info)
    assert fov.fx == pytest.approx(320.0 / math.tan(math.radians(30.0))) and (fov.cx, fov.cy) == (
        320.0,
        240.0,
    )
    assert FovCamera(90.0).camera(info).fx == pytest.approx(320.0)
    assert ExplicitCamera(500.0, 510.0, 300.0, 200.0).camera(info) == Camera(500.0, 510.0, 300.0, 200.0)
    with pytest.raises(InputError):
        ExplicitCamera(-1.0, 500.0, 300.0, 200.0)
    with pytest.raises(InputError, match="field of view"):
        FovCamera(200.0)
    known = Camera(400.0, 400.0, 320.0, 240.0)
    assert SequenceCamera(StillSequence(np.zeros((480, 640, 3)), known)).camera(info) == known
    with pytest.raises(InputError, match="has no camera of its own"):
        SequenceCamera(StillSequence(np.zeros((480, 640, 3)))).camera(info)
    assert FovCamera().describe() == {"kind": "fov", "horizontal_fov_deg": 60.0}


# --- precomputed depth ------------------------------------------------------------------------------------


def test_precomputed_png_depth_in_millimetres(tmp_path: Path) -> None:
    millimetres = np.full((24, 32), 2500, np.uint16)
    millimetres[0, 0] = 0
    cv2.imwrite(str(tmp_path / "000003.png"), millimetres)
    provider = PrecomputedDepth(tmp_path)
    depth = provider.estimate(FrameContext(blank(24, 32).sequence, 3), np.empty((0, 5)))
    assert depth.dtype == np.float32 and depth[5, 5] == pytest.approx(2.5) and np.isnan(depth[0, 0])
    with pytest.raises(InputError, match=r"no depth map for frame 4 \(000004\.png or 000004\.npy\)"):
        provider.estimate(FrameContext(blank(24, 32).sequence, 4), np.empty((0, 5)))
    with pytest.raises(InputError, match=r"000003\.png: depth map is 32x24 but frame 3 is 40x30"):
        provider.estimate(FrameContext(blank(30, 40).sequence, 3), np.empty((0, 5)))
    cv2.imwrite(str(tmp_path / "000005.png"), np.zeros((24, 32), np.uint8))
    with pytest.raises(InputError, match="expected 16-bit"):
        provider.estimate(FrameContext(blank(24, 32).sequence, 5), np.empty((0, 5)))


def test_precomputed_npy_depth_masks_nonfinite_and_warns_once(tmp_path: Path) -> None:
    for frame in (1, 2):
        depth = np.full((24, 32), 4.0, np.float32)
        depth[0, :3] = [np.nan, np.inf, -np.inf]
        np.save(tmp_path / f"{frame:06d}.npy", depth)
    np.save(tmp_path / "000003.npy", np.ones((24, 31)))
    provider = PrecomputedDepth(tmp_path)
    sequence = blank(24, 32).sequence
    with pytest.warns(UserWarning, match=r"000001\.npy: 3 NaN or infinite depth pixels in frame 1"):
        first = provider.estimate(FrameContext(sequence, 1), np.empty((0, 5)))
    assert np.isnan(first[0, :3]).all() and first[5, 5] == 4.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        provider.estimate(FrameContext(sequence, 2), np.empty((0, 5)))
    assert provider.nonfinite_pixels == 6
    with pytest.raises(InputError, match=r"000003\.npy: depth map is 31x24 but frame 3 is 32x24"):
        provider.estimate(FrameContext(sequence, 3), np.empty((0, 5)))
    with pytest.raises(InputError, match="folder does not exist"):
        PrecomputedDepth(tmp_path / "nothing")


# --- precomputed masks ------------------------------------------------------------------------------------


def test_mask_npz_round_trip_and_matching(tmp_path: Path) -> None:
    first = InstanceMask(2, 3, np.array([[1, 0, 1], [1, 1, 0]], bool))
    second = InstanceMask(10, 12, np.ones((4, 5), bool))
    write_mask_npz(
        tmp_path / "000001.npz", (24, 32), np.array([[2, 3, 5, 5], [10, 12, 15, 16]], float), [first, second]
    )
    shape, boxes, masks = read_mask_npz(tmp_path / "000001.npz")
    assert shape == (24, 32) and boxes.shape == (2, 4)
    np.testing.assert_array_equal(masks[0].bitmap, first.bitmap)
    assert (masks[1].x0, masks[1].y0) == (10, 12)
    provider = PrecomputedMasks(tmp_path)
    prompts = np.array([[10, 12, 15, 16.5], [2, 3, 5, 5], [20, 0, 30, 5]])
    got = provider.segment(blank(24, 32), prompts)
    np.testing.assert_array_equal(got[0].bitmap, second.bitmap)
    np.testing.assert_array_equal(got[1].bitmap, first.bitmap)
    assert got[2].bitmap.shape == (5, 10) and got[2].bitmap.all()  # no stored mask there: the box
    assert provider.unmatched_prompts == 1
    assert PrecomputedMasks(tmp_path, missing="empty").segment(blank(24, 32), prompts[2:])[0].area == 0
    with pytest.raises(InputError, match=r"000001\.npz: masks are 32x24 but frame 1 is 40x30"):
        provider.segment(blank(30, 40), prompts)
    with pytest.raises(InputError, match="no masks for frame 2"):
        provider.segment(FrameContext(blank(24, 32).sequence, 2), prompts)


def test_id_png_masks(tmp_path: Path) -> None:
    ids = np.zeros((24, 32), np.uint16)
    ids[2:10, 3:8] = 2001
    ids[12:20, 20:30] = 2005
    cv2.imwrite(str(tmp_path / "000001.png"), ids)
    masks = PrecomputedMasks(tmp_path).segment(blank(24, 32), np.array([[20, 12, 30, 20.5], [3, 2, 8, 10]]))
    assert (masks[0].x0, masks[0].y0, masks[0].bitmap.shape) == (20, 12, (8, 10))
    assert (masks[1].x0, masks[1].y0, masks[1].area) == (3, 2, 40)


def test_corrupt_mask_file(tmp_path: Path) -> None:
    np.savez(tmp_path / "000001.npz", boxes=np.zeros((1, 4)))
    with pytest.raises(InputError, match="mask file lacks image_shape"):
        PrecomputedMasks(tmp_path).segment(blank(24, 32), np.array([[0, 0, 5, 5.0]]))
    (tmp_path / "000002.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(InputError, match=r"000002\.npz: cannot read mask file"):
        PrecomputedMasks(tmp_path).segment(
            FrameContext(blank(24, 32).sequence, 2), np.array([[0, 0, 5, 5.0]])
        )
    np.save(tmp_path / "000003.npy", np.ones((24, 32)))
    (tmp_path / "000003.npy").write_bytes((tmp_path / "000003.npy").read_bytes()[:200])
    with pytest.raises(InputError, match=r"000003\.npy: cannot read the depth map of frame 3"):
        PrecomputedDepth(tmp_path).estimate(FrameContext(blank(24, 32).sequence, 3), np.empty((0, 5)))


# --- precomputed embeddings -------------------------------------------------------------------------------


def test_precomputed_embeddings(tmp_path: Path) -> None:
    folder = tmp_path / "emb"
    folder.mkdir()
    np.save(folder / "000001.npy", np.array([[3.0, 4.0], [0.0, 2.0]]))
    np.save(folder / "000002.npy", np.array([[np.nan, 1.0]]))
    provider = PrecomputedEmbeddings(folder)
    boxes = np.array([[0, 0, 5, 5, 0.9], [5, 5, 9, 9, 0.8]])
    np.testing.assert_allclose(provider.embed(blank(), boxes), [[0.6, 0.8], [0.0, 1.0]])
    assert provider.embed(FrameContext(blank().sequence, 7), np.empty((0, 5))).shape == (0, 2)
    with pytest.raises(
        InputError, match=r"000001\.npy: embeddings of frame 1 have shape \(2, 2\); expected \(1, D\)"
    ):
        provider.embed(blank(), boxes[:1])
    with pytest.raises(InputError, match="NaN"):
        provider.embed(FrameContext(blank().sequence, 2), boxes[:1])
    with pytest.raises(InputError, match=r"no embeddings for frame 3 \(000003\.npy\)"):
        provider.embed(FrameContext(blank().sequence, 3), boxes)
    archive = tmp_path / "embeddings.npz"
    np.savez(archive, **{"000001": np.array([[1.0, 0.0, 0.0]])})
    packed = PrecomputedEmbeddings(archive)
    np.testing.assert_allclose(packed.embed(blank(), boxes[:1]), [[1.0, 0.0, 0.0]])
    with pytest.raises(InputError, match="no array named '000002'"):
        packed.embed(FrameContext(blank().sequence, 2), boxes[:1])
