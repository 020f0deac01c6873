"""Perception providers from command-line choices (`--detector`, `--depth`, `--masks`, `--reid`, `--camera`).

`auto` means: the exact synthetic provider on a synthetic scenario; on real footage, the sequence's own
files where they exist (det/det.txt; depth/, masks/ and camera.txt, as an exported scenario has them)
and nothing where a choice is needed but not given - then the error names the choices. Nothing falls
back silently: a model that is asked for must load.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from grasp_viewer.run.choices import CAMERAS, DEPTHS, DETECTORS, MASKS, REIDS, PerceptionChoice
from tracker.config import TrackerConfig
from tracker.errors import InputError
from tracker.io.file_kinds import not_a_file
from tracker.io.mot_sequence import MotSequence
from tracker.io.outputs import check_folder
from tracker.io.sequence import Sequence
from tracker.io.synthetic.sequence import SyntheticSequence
from tracker.perception.base import CameraSource, DepthEstimator, Detector, Embedder, Segmenter
from tracker.perception.cache import PerceptionCache
from tracker.perception.pipeline import Perception, sequence_identity

if TYPE_CHECKING:
    from tracker.perception.synthetic import SyntheticPerception


def _own(sequence: Sequence, name: str) -> Path | None:
    """A perception input a MOTChallenge folder holds itself (MotSequence.own_file), else None."""
    return sequence.own_file(name) if isinstance(sequence, MotSequence) else None


def _check(value: str, allowed: tuple[str, ...], flag: str) -> str:
    if value not in allowed:
        raise InputError(f"{flag} must be one of {', '.join(allowed)}; got {value!r}")
    return value


def _first_of(*rules: tuple[bool, str]) -> str | None:
    """`auto` where several inputs could serve: the kind of the first rule that holds, in order."""
    return next((kind for holds, kind in rules if holds), None)


def _resolve_auto(kind: str, synthetic: object, needed: bool, missing: str) -> str:
    """`auto`: the synthetic provider on a scenario, `none` where the tracker does not need the input,
    else InputError(missing) naming the choices; any other kind as given."""
    if kind != "auto":
        return kind
    if synthetic is not None:
        return "synthetic"
    if not needed:
        return "none"
    raise InputError(missing)


def build_perception(sequence: Sequence, choice: PerceptionChoice, config: TrackerConfig) -> Perception:
    """The providers for one sequence; raises InputError when a needed input has no source."""
    synthetic = None
    if isinstance(sequence, SyntheticSequence):
        from tracker.perception.synthetic import SyntheticPerception

        synthetic = SyntheticPerception.for_sequence(sequence)
    camera = _camera(sequence, choice, synthetic)
    detector = _detector(sequence, choice, synthetic)
    needs_depth = config.needs_depth
    depth = _depth(sequence, choice, synthetic, camera, needs_depth)
    # Masks shape the clouds (with depth) and are mask IoU's pixels (with or without depth).
    needs_masks = (depth is not None or config.needs_masks) and config.projection == "mask"
    segmenter = _segmenter(sequence, choice, synthetic, needs_masks)
    embedder = _embedder(choice, synthetic, config.appearance)
    cache = None if choice.no_cache else PerceptionCache(choice.cache_dir, recompute=choice.recompute)
    if cache is not None:
        # Now, not at the first chunk written mid-run.
        check_folder(
            cache.root, "the perception cache", "choose another with --cache-dir, or pass --no-cache"
        )
        cache_ground_truth(sequence, cache)
    return Perception(detector, depth, segmenter, embedder, camera, cache)


def perception_config(configs: list[TrackerConfig]) -> TrackerConfig:
    """A config whose perception holds every component any of `configs` needs.

    build_perception chooses components from needs_depth, needs_masks, projection and appearance only; the
    cached value of a component does not depend on the config, so each job's perception is a subset of
    this one.
    """
    needs_depth = any(c.needs_depth for c in configs)
    masked = any((c.needs_depth or c.needs_masks) and c.projection == "mask" for c in configs)
    return TrackerConfig(
        depth_state=needs_depth,
        association="mask_iou" if masked and not needs_depth else "iou2d",
        projection="mask" if masked else "box",
        appearance=any(c.appearance for c in configs),
    )


def cache_ground_truth(sequence: Sequence, cache: PerceptionCache) -> None:
    """Keep a scenario's ground truth in the cache beside its perception: it takes a render per frame,
    which a run on cached perception would otherwise spend most of its time on. Other sequences read
    theirs from a file."""
    if isinstance(sequence, SyntheticSequence):
        description = {"annotations": "geometry render"}
        sequence.keep_annotations_in(cache.component(sequence_identity(sequence), "annotations", description))


def _detector(
    sequence: Sequence, choice: PerceptionChoice, synthetic: SyntheticPerception | None
) -> Detector:
    kind = _check(choice.detector, DETECTORS, "--detector")
    if kind == "auto":
        public = sequence.public_detections_file
        found = _first_of(
            (choice.detections is not None, "file"),
            (synthetic is not None, "synthetic"),
            (public is not None and public.is_file(), "public"),
        )
        if found is None:
            raise InputError(
                f"{sequence.source}: no detections: pass --detections FILE, "
                "or --detector yolox --detector-model PATH"
            )
        kind = found
    if kind == "synthetic":
        if synthetic is None:
            raise InputError(f"--detector synthetic works on synthetic scenarios only, not {sequence.source}")
        return synthetic.detector
    if kind in ("file", "public"):
        from tracker.perception.detection_file import DetectionFileDetector

        path = choice.detections
        if kind == "public" or path is None:
            path = sequence.public_detections_file
            if path is None:
                raise InputError(f"--detector {kind} needs --detections FILE for {sequence.source}")
        problem = not_a_file(Path(path))
        if problem is not None:
            raise InputError(f"{path}: detections file {problem}")
        return DetectionFileDetector(Path(path), min_score=choice.detector_min_score)
    from tracker.perception.yolox import YoloxDetector

    return YoloxDetector(choice.detector_model)


def _camera(
    sequence: Sequence, choice: PerceptionChoice, synthetic: SyntheticPerception | None
) -> CameraSource:
    from tracker.perception import intrinsics

    kind = _check(choice.camera, CAMERAS, "--camera")
    own = _own(sequence, "camera.txt")
    if kind == "auto":
        kind = (
            _first_of(
                (choice.camera_file is not None, "ucmc"),
                (choice.intrinsics is not None, "explicit"),
                (synthetic is not None or sequence.camera is not None, "sequence"),
                (own is not None, "ucmc"),
            )
            or "fov"
        )
    if kind == "sequence":
        return synthetic.camera if synthetic is not None else intrinsics.SequenceCamera(sequence)
    if kind == "ucmc":
        camera_file = choice.camera_file or (own if choice.camera == "auto" else None)
        if camera_file is None:
            raise InputError("--camera ucmc needs --camera-file PATH (a UCMCTrack camera file)")
        return intrinsics.UcmcCameraSource(camera_file)
    if kind == "explicit":
        if choice.intrinsics is None:
            raise InputError("--camera explicit needs --intrinsics FX,FY,CX,CY")
        return intrinsics.ExplicitCamera(*choice.intrinsics)
    return intrinsics.FovCamera(choice.fov_deg, assumed=choice.camera == "auto")


def _depth(
    sequence: Sequence,
    choice: PerceptionChoice,
    synthetic: SyntheticPerception | None,
    camera: CameraSource,
    needed: bool,
) -> DepthEstimator | None:
    kind = _check(choice.depth, DEPTHS, "--depth")
    depth_dir = choice.depth_dir
    if kind == "auto" and needed and _own(sequence, "depth") is not None:
        kind, depth_dir = "precomputed", depth_dir or _own(sequence, "depth")
    kind = _resolve_auto(
        kind,
        synthetic,
        needed,
        f"{sequence.source}: this tracker configuration needs depth; choose --depth "
        "depth-anything, box-height, ground-plane or precomputed (or --preset ocsort for a 2D run)",
    )
    if kind == "none":
        if needed:
            raise InputError(
                "--depth none, but the tracker configuration needs depth (voxel IoU, DANC or DOCM)"
            )
        return None
    if kind in ("synthetic", "synthetic-mono"):
        if synthetic is None:
            raise InputError(f"--depth {kind} works on synthetic scenarios only, not {sequence.source}")
        if kind == "synthetic":
            return synthetic.depth
        from tracker.perception.synthetic_mono import SyntheticMonoDepth

        try:
            return SyntheticMonoDepth(synthetic.depth.sequence, noise=choice.depth_noise)
        except ValueError as error:
            raise InputError(f"--depth-noise: {error}") from None
    from tracker.perception import depth_priors

    if kind == "box-height":
        return depth_priors.BoxHeightDepth(camera, person_height_m=choice.person_height_m)
    if kind == "ground-plane":
        if choice.camera_file is None:
            raise InputError("--depth ground-plane needs --camera-file PATH (a UCMCTrack camera file)")
        return depth_priors.GroundPlaneDepth.from_file(choice.camera_file)
    if kind == "precomputed":
        from tracker.perception.precomputed import PrecomputedDepth

        if depth_dir is None:
            raise InputError("--depth precomputed needs --depth-dir FOLDER")
        return PrecomputedDepth(depth_dir, unit=choice.depth_unit)
    from tracker.perception.depth_anything import DepthAnythingV2

    return DepthAnythingV2(choice.depth_model) if choice.depth_model is not None else DepthAnythingV2()


def _segmenter(
    sequence: Sequence, choice: PerceptionChoice, synthetic: SyntheticPerception | None, needed: bool
) -> Segmenter | None:
    kind = _check(choice.masks, MASKS, "--masks")
    masks_dir = choice.masks_dir
    if kind == "auto" and needed and _own(sequence, "masks") is not None:
        kind, masks_dir = "precomputed", masks_dir or _own(sequence, "masks")
    kind = _resolve_auto(
        kind,
        synthetic,
        needed,
        "mask-guided projection needs masks: choose --masks efficienttam, grabcut, box or "
        "precomputed (or --projection box)",
    )
    if kind == "none":
        if needed:
            raise InputError("--masks none, but --projection mask needs masks (use --projection box)")
        return None
    if kind == "synthetic":
        if synthetic is None:
            raise InputError("--masks synthetic works on synthetic scenarios only")
        return synthetic.segmenter
    if kind == "grabcut":
        from tracker.perception.grabcut import GrabCutSegmenter

        return GrabCutSegmenter()
    if kind == "box":
        from tracker.perception.box_masks import BoxMaskSegmenter

        return BoxMaskSegmenter()
    if kind == "precomputed":
        from tracker.perception.precomputed import PrecomputedMasks

        if masks_dir is None:
            raise InputError("--masks precomputed needs --masks-dir FOLDER")
        return PrecomputedMasks(masks_dir)
    from tracker.perception.efficienttam import EfficientTAMSegmenter

    return (
        EfficientTAMSegmenter(choice.masks_model)
        if choice.masks_model is not None
        else EfficientTAMSegmenter()
    )


def _auto_reid(synthetic: SyntheticPerception | None, wanted: bool) -> str:
    """`--reid auto`: the scenario's own embeddings, or the default ReID model where its weights are in the
    model folders; appearance asked for (the grasptrack preset) with neither is an error naming the
    choices, as for depth and masks: appearance is never dropped silently."""
    if not wanted:
        return "none"
    if synthetic is not None:
        return "synthetic"
    from tracker.perception.onnx_models import find_weights
    from tracker.perception.reid import KNOWN_WEIGHTS

    searched, found = find_weights(KNOWN_WEIGHTS[0].relative_path)
    if found is not None:
        return "onnx"
    raise InputError(
        "appearance (on in this tracker config) needs ReID embeddings, and no ReID model was found at "
        f"{', '.join(map(str, searched))}: choose --reid onnx --reid-model PATH or --reid precomputed "
        "--reid-file PATH, or run without appearance with --reid none or --no-appearance"
    )


def _embedder(
    choice: PerceptionChoice, synthetic: SyntheticPerception | None, wanted: bool
) -> Embedder | None:
    kind = _check(choice.reid, REIDS, "--reid")
    if kind == "auto":
        kind = _auto_reid(synthetic, wanted)
    if kind == "none" or not wanted:
        return None
    if kind == "synthetic":
        if synthetic is None:
            raise InputError("--reid synthetic works on synthetic scenarios only")
        return synthetic.embedder
    if kind == "precomputed":
        from tracker.perception.precomputed import PrecomputedEmbeddings

        if choice.reid_file is None:
            raise InputError("--reid precomputed needs --reid-file PATH")
        return PrecomputedEmbeddings(choice.reid_file)
    from tracker.perception.reid import OnnxReidEmbedder

    return OnnxReidEmbedder(choice.reid_model)
