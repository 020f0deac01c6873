"""Ray-cast renderer: image, exact metric depth, instance ids, full-extent boxes and visibility per frame.

Every pixel's ray passes through its centre (u + 0.5, v + 0.5), the convention the tracker back-projects
with, and depth is the camera-frame z of the hit point, so back-projected clouds lie exactly on the
rendered surfaces. Each figure is ray-cast on its own over the pixels of its projected box (each
ellipsoid only over its own projected box) into a private z-buffer; that buffer gives the figure's
unoccluded coverage (including what falls outside the image, for visibility) and is then composited
into the frame by a z-test. The static backdrop (ground, wall, sky) is ray-cast once per camera.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tracker.geometry import Camera
from tracker.io.synthetic.body import Part, pose_figure
from tracker.io.synthetic.scene import Backdrop, CameraRig, Scene, Walker
from tracker.io.synthetic.shading import (
    SUN_DIRECTION_WORLD,
    figure_albedo,
    fog,
    ground_colour,
    lambert,
    sky_colour,
    wall_colour,
)
from tracker.masks import InstanceMask, box_pixel_bounds

NEAR_M = 0.05
"""Hits closer to the camera than this are ignored (a figure walking through the camera)."""
SHADOW_RADIUS_M = 0.4
"""Radius of the soft contact shadow under each figure (nominal height; scales with the figure)."""


@dataclass(frozen=True)
class FrameAnnotations:
    """Ground truth of one frame for the people whose full-extent box touches the image, by GT id."""

    ids: np.ndarray
    """(n,) int64 GT ids, ascending."""
    boxes: np.ndarray
    """(n, 4) x1, y1, x2, y2 full-extent (amodal) boxes: the exact projected extent of the whole figure,
    not clipped to the image (MOT17 ground truth convention)."""
    visibility: np.ndarray
    """(n,) visible pixels / pixels the figure would cover with nothing in front and no image border."""
    visible_pixels: np.ndarray
    covered_pixels: np.ndarray

    def as_rows(self) -> np.ndarray:
        """(n, 8) float64 rows id, box, visibility, visible and covered pixels: exact (ids and counts
        are integers far below 2^53), for the cache."""
        return np.column_stack(
            [self.ids, self.boxes, self.visibility, self.visible_pixels, self.covered_pixels]
        ).astype(np.float64)

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> FrameAnnotations:
        rows = rows.reshape(-1, 8)
        return cls(
            ids=rows[:, 0].astype(np.int64),
            boxes=rows[:, 1:5].copy(),
            visibility=rows[:, 5].copy(),
            visible_pixels=rows[:, 6].astype(np.int64),
            covered_pixels=rows[:, 7].astype(np.int64),
        )


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame. image is None for a geometry-only render (ground truth without shading)."""

    index: int
    image: np.ndarray | None
    depth: np.ndarray
    """(H, W) float32 metres, camera-frame z; NaN where the ray hits nothing (sky)."""
    instance_ids: np.ndarray
    """(H, W) uint16 GT id of the figure seen at each pixel, 0 for the backdrop."""
    annotations: FrameAnnotations

    def mask(self, person_id: int) -> InstanceMask:
        """The visible pixels of one person as a cropped InstanceMask (empty if none are visible)."""
        where = np.flatnonzero(self.annotations.ids == person_id)
        if where.size == 0:
            return InstanceMask.empty()
        height, width = self.instance_ids.shape
        r0, r1, c0, c1 = box_pixel_bounds(self.annotations.boxes[where[0]])
        r0, c0 = max(r0, 0), max(c0, 0)
        crop = InstanceMask.from_full(
            self.instance_ids[r0 : min(r1, height), c0 : min(c1, width)] == person_id
        )
        return InstanceMask(crop.x0 + c0, crop.y0 + r0, crop.bitmap) if crop.area else crop


@dataclass(frozen=True)
class _BackdropLayer:
    depth: np.ndarray
    colour: np.ndarray
    ground_xy: np.ndarray
    """(H, W, 2) world X, Y where a pixel sees the ground, NaN elsewhere (for contact shadows)."""


def ellipsoid_bounds(
    centres: np.ndarray, axes: np.ndarray, camera: Camera, image_shape: tuple[int, int]
) -> np.ndarray:
    """Exact image bounding boxes (K, 4) of camera-frame ellipsoids, from their dual image conics.

    An ellipsoid not entirely in front of the camera has no bounded image; it gets the whole image
    (its rays are still cast exactly, only the window is not tight).
    """
    height, width = image_shape
    k = camera.matrix
    # Dual quadric of {c + M s}: M M^T - c c^T; the image's dual conic is K (M M^T - c c^T) K^T.
    shape = axes @ np.swapaxes(axes, 1, 2) - centres[:, :, None] * centres[:, None, :]
    conic = k @ shape @ k.T
    c00, c11, c22 = conic[:, 0, 0], conic[:, 1, 1], conic[:, 2, 2]
    c02, c12 = conic[:, 0, 2], conic[:, 1, 2]
    in_front = centres[:, 2] - np.linalg.norm(axes[:, 2, :], axis=1) > NEAR_M
    with np.errstate(invalid="ignore", divide="ignore"):
        du = np.sqrt(np.maximum(c02**2 - c00 * c22, 0.0)) / np.abs(c22)
        dv = np.sqrt(np.maximum(c12**2 - c11 * c22, 0.0)) / np.abs(c22)
        u, v = c02 / c22, c12 / c22
    bounds = np.stack([u - du, v - dv, u + du, v + dv], axis=1)
    bounds[~in_front] = [0.0, 0.0, float(width), float(height)]
    return bounds


def cast_ellipsoid(
    centre: np.ndarray, inverse_axes: np.ndarray, window: tuple[int, int, int, int], camera: Camera
) -> np.ndarray:
    """Depth (h, w) of the first hit of each pixel's ray with one ellipsoid over the pixel window
    (row0, row1, col0, col1), inf where the ray misses.

    In the ellipsoid's unit-sphere coordinates the ray t * (du, dv, 1) is t * e - f with e = N (du, dv, 1),
    N = M^-1, f = N c; |t e - f| = 1 is a quadratic in t whose coefficients are separable in du and dv:
    the ellipsoid's ten are formed here and each pixel's quadratic is solved by a compiled loop.
    """
    from tracker.io.synthetic.render_kernels import ellipsoid_hits  # numba: loaded when a frame renders

    n0, n1, n2 = inverse_axes[:, 0], inverse_axes[:, 1], inverse_axes[:, 2]
    f = inverse_axes @ centre
    coefficients = np.array(
        [
            n0 @ n0,
            n1 @ n1,
            2.0 * (n0 @ n1),
            2.0 * (n0 @ n2),
            2.0 * (n1 @ n2),
            n2 @ n2,
            n0 @ f,
            n1 @ f,
            n2 @ f,
            f @ f - 1.0,
        ]
    )
    focal_and_centre = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    return ellipsoid_hits(coefficients, *window, focal_and_centre, NEAR_M)


def surface_coordinates(
    centre: np.ndarray,
    inverse_axes: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    depth: np.ndarray,
    camera: Camera,
) -> np.ndarray:
    """Unit-sphere coordinates (n, 3) of the hit points of pixels (rows, cols) at the given depths."""
    rays = np.stack(
        [(cols + 0.5 - camera.cx) / camera.fx, (rows + 0.5 - camera.cy) / camera.fy, np.ones(rows.size)],
        axis=1,
    )
    return (depth[:, None] * rays - centre) @ inverse_axes.T


@functools.lru_cache(maxsize=4)
def _backdrop(rig: CameraRig, backdrop: Backdrop) -> _BackdropLayer:
    """Ground plane, far wall and sky as seen by a static camera (shared by renderers; read-only arrays)."""
    camera = rig.camera
    rows, cols = np.mgrid[0 : rig.height, 0 : rig.width]
    rays = np.stack(
        [(cols + 0.5 - camera.cx) / camera.fx, (rows + 0.5 - camera.cy) / camera.fy, np.ones(rows.shape)],
        axis=-1,
    )
    rays_world = rays @ rig.rotation  # R^T d, without the translation
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ground = np.where(rays_world[..., 2] < 0.0, -rig.height_m / rays_world[..., 2], np.inf)
        t_wall = np.where(rays_world[..., 1] > 0.0, backdrop.wall_distance_m / rays_world[..., 1], np.inf)
    wall_z = rig.height_m + t_wall * rays_world[..., 2]
    t_wall = np.where((wall_z >= 0.0) & (wall_z <= backdrop.wall_height_m), t_wall, np.inf)
    on_ground = t_ground < t_wall
    depth = np.minimum(t_ground, t_wall)
    sky = ~np.isfinite(depth)
    ground, wall = on_ground & ~sky, ~on_ground & ~sky
    hits = rig.centre + np.where(sky, 0.0, depth)[..., None] * rays_world
    colour = np.empty((rig.height, rig.width, 3))
    distance = np.linalg.norm(hits - rig.centre, axis=-1)
    colour[ground] = fog(
        ground_colour(hits[ground, 0], hits[ground, 1], backdrop), distance[ground], backdrop
    )
    colour[wall] = fog(wall_colour(hits[wall, 0], hits[wall, 2], backdrop), distance[wall], backdrop)
    colour[sky] = sky_colour(rows[sky], rig.height, backdrop)
    ground_xy = np.where(ground[..., None], hits[..., :2], np.nan)
    layer = _BackdropLayer(
        depth=np.where(sky, np.nan, depth),
        colour=(255.0 * colour).astype(np.float32),
        ground_xy=ground_xy,
    )
    for array in (layer.depth, layer.colour, layer.ground_xy):
        array.flags.writeable = False
    return layer


@dataclass
class _FigureLayer:
    """One figure ray-cast on its own: its z-buffer and colours over its (unclipped) pixel window."""

    person_id: int
    box: np.ndarray
    window: tuple[int, int, int, int]
    depth: np.ndarray
    colour: np.ndarray | None


class Renderer:
    """Renders frames of a scene; the static backdrop is ray-cast once per camera and shared."""

    def __init__(self, scene: Scene, seed: int) -> None:
        self.scene = scene
        self.seed = seed
        self._camera = scene.rig.camera
        self._light = scene.rig.rotation @ SUN_DIRECTION_WORLD

    @property
    def backdrop(self) -> _BackdropLayer:
        return _backdrop(self.scene.rig, self.scene.backdrop)

    def render(self, frame: int, shade: bool = True) -> RenderedFrame:
        """Frame `frame` (1-based). shade=False skips colours (ground truth and masks only)."""
        rig = self.scene.rig
        shape = (rig.height, rig.width)
        backdrop = self.backdrop
        depth = backdrop.depth.astype(np.float64)
        ids = np.zeros(shape, np.uint16)
        colour = backdrop.colour.copy() if shade else None
        layers = [
            layer
            for walker in sorted(self.scene.walkers, key=lambda w: w.person_id)
            if (layer := self._figure_layer(walker, frame - 1, shade)) is not None
        ]
        if colour is not None:
            for layer in layers:
                self._contact_shadow(colour, walker_by_id(self.scene, layer.person_id), frame - 1)
        for layer in layers:
            _composite(layer, depth, ids, colour)
        annotations = _annotate(layers, ids)
        image = self._finish_image(colour, frame) if colour is not None else None
        return RenderedFrame(frame, image, depth.astype(np.float32), ids, annotations)

    def _figure_layer(self, walker: Walker, frame_index: int, shade: bool) -> _FigureLayer | None:
        rig, camera = self.scene.rig, self._camera
        body = pose_figure(walker, frame_index)
        centres = rig.to_camera(body.centres)
        axes = rig.rotation @ body.axes
        bounds = ellipsoid_bounds(centres, axes, camera, (rig.height, rig.width))
        box = np.array([*bounds[:, :2].min(axis=0), *bounds[:, 2:].max(axis=0)])
        if box[2] <= 0 or box[3] <= 0 or box[0] >= rig.width or box[1] >= rig.height:
            return None
        r0, r1, c0, c1 = box_pixel_bounds(box)
        layer_depth = np.full((r1 - r0, c1 - c0), np.inf)
        layer_colour = np.zeros((r1 - r0, c1 - c0, 3), np.float32) if shade else None
        inverses = np.linalg.inv(axes)
        for k in range(body.parts.size):
            pr0, pr1, pc0, pc1 = box_pixel_bounds(bounds[k])
            pr0, pc0 = max(pr0, r0), max(pc0, c0)
            pr1, pc1 = min(pr1, r1), min(pc1, c1)
            if pr1 <= pr0 or pc1 <= pc0:
                continue
            t = cast_ellipsoid(centres[k], inverses[k], (pr0, pr1, pc0, pc1), camera)
            window = (slice(pr0 - r0, pr1 - r0), slice(pc0 - c0, pc1 - c0))
            nearer = t < layer_depth[window]
            layer_depth[window][nearer] = t[nearer]
            if layer_colour is not None and nearer.any():
                rows, cols = np.nonzero(nearer)
                local = surface_coordinates(
                    centres[k], inverses[k], rows + pr0, cols + pc0, t[nearer], camera
                )
                layer_colour[window][nearer] = self._shade_part(
                    Part(int(body.parts[k])), local, inverses[k], walker
                )
        return _FigureLayer(walker.person_id, box, (r0, r1, c0, c1), layer_depth, layer_colour)

    def _shade_part(
        self, part: Part, local: np.ndarray, inverse_axes: np.ndarray, walker: Walker
    ) -> np.ndarray:
        """Lit colour (n, 3), 0-255, of hit points given in the part's unit-sphere coordinates."""
        # The gradient of |M^-1 (p - c)|^2 is M^-T s: the surface normal in camera coordinates.
        normals = local @ inverse_axes
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        albedo = figure_albedo(part, local, walker.look)
        return 255.0 * albedo * lambert(normals, self._light)[:, None]

    def _contact_shadow(self, colour: np.ndarray, walker: Walker, frame_index: int) -> None:
        """Darken the ground around the figure's feet (image only; depth is unaffected)."""
        rig = self.scene.rig
        radius = SHADOW_RADIUS_M * walker.look.height_m / 1.7
        x, y = walker.ground_xy[frame_index]
        corners = np.array([[x + dx, y + dy, 0.0] for dx in (-radius, radius) for dy in (-radius, radius)])
        corners_camera = rig.to_camera(corners)
        if (corners_camera[:, 2] <= NEAR_M).any():
            return
        pixels = self._camera.project(corners_camera)
        r0, r1, c0, c1 = box_pixel_bounds(np.array([*pixels.min(axis=0), *pixels.max(axis=0)]))
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, rig.height), min(c1, rig.width)
        if r1 <= r0 or c1 <= c0:
            return
        ground = self.backdrop.ground_xy[r0:r1, c0:c1]
        with np.errstate(invalid="ignore"):
            reach = np.hypot(ground[..., 0] - x, ground[..., 1] - y) / radius
        darkening = np.where(reach < 1.0, 0.55 + 0.45 * reach**2, 1.0)
        colour[r0:r1, c0:c1] *= darkening[..., None]

    def _finish_image(self, colour: np.ndarray, frame: int) -> np.ndarray:
        """Add seeded sensor noise and quantise to uint8 RGB.

        The noise is the sum of two 3-bit uniforms from one random byte per channel: triangular on
        [-7, 7] with a standard deviation of about 3.2 levels, ten times cheaper than Gaussian draws.
        """
        rng = np.random.default_rng([self.seed, IMAGE_NOISE_STREAM, frame])
        draws = np.frombuffer(rng.bytes(colour.size), np.uint8).reshape(colour.shape)
        noise = (draws & 7) + ((draws >> 3) & 7)
        noisy = colour + noise.astype(np.float32) - np.float32(7.0 - 0.5)  # + 0.5 rounds on truncation
        return np.clip(noisy, 0.0, 255.0).astype(np.uint8)


IMAGE_NOISE_STREAM = 1
"""Random stream id of the image noise (each noisy quantity has its own, see detections.py)."""


def walker_by_id(scene: Scene, person_id: int) -> Walker:
    return next(w for w in scene.walkers if w.person_id == person_id)


def _composite(layer: _FigureLayer, depth: np.ndarray, ids: np.ndarray, colour: np.ndarray | None) -> None:
    """z-test one figure's layer into the frame buffers (only the part inside the image)."""
    height, width = ids.shape
    r0, r1, c0, c1 = layer.window
    fr0, fr1, fc0, fc1 = max(r0, 0), min(r1, height), max(c0, 0), min(c1, width)
    if fr1 <= fr0 or fc1 <= fc0:
        return
    inner = (slice(fr0 - r0, fr1 - r0), slice(fc0 - c0, fc1 - c0))
    frame = (slice(fr0, fr1), slice(fc0, fc1))
    candidate = layer.depth[inner]
    # NaN backdrop (sky) compares False, so treat it as infinitely far.
    front = candidate < np.where(np.isnan(depth[frame]), np.inf, depth[frame])
    depth[frame][front] = candidate[front]
    ids[frame][front] = layer.person_id
    if colour is not None and layer.colour is not None:
        colour[frame][front] = layer.colour[inner][front]


def _annotate(layers: list[_FigureLayer], ids: np.ndarray) -> FrameAnnotations:
    height, width = ids.shape
    person_ids, boxes, visible, covered = [], [], [], []
    for layer in layers:
        r0, r1, c0, c1 = layer.window
        frame = (slice(max(r0, 0), min(r1, height)), slice(max(c0, 0), min(c1, width)))
        person_ids.append(layer.person_id)
        boxes.append(layer.box)
        visible.append(int(np.count_nonzero(ids[frame] == layer.person_id)))
        covered.append(int(np.count_nonzero(np.isfinite(layer.depth))))
    visible_pixels = np.array(visible, dtype=np.int64)
    covered_pixels = np.array(covered, dtype=np.int64)
    return FrameAnnotations(
        ids=np.array(person_ids, dtype=np.int64),
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4),
        visibility=visible_pixels / np.maximum(covered_pixels, 1),
        visible_pixels=visible_pixels,
        covered_pixels=covered_pixels,
    )
