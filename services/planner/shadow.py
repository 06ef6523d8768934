"""The open hand in the object's shadow, for the ``multi_approach`` planner: the hidden back checked
pixel by pixel.

The hidden back (:mod:`zgrasp.services.planner.hidden_back`) stands for the space behind the
observed surface with points: a few hundred observed points, each pushed along its ray a few
times. A finger is about 10 mm thick, and where those points lie farther apart than that it can
fall between them into the object. It happens most where the sensor's samples are sparse: a tall
box's top seen at a grazing angle returns one pixel in ten, and the finger planned to come down on
the top's far side, behind the dense front face, meets nothing modelled there.

So each grasp that passes the point check is asked once more, on the image itself: a sample of
the open hand is *in the object's shadow* when

- its own pixel saw nothing beyond it (a return there farther than the sample would show the ray
  passed through it: free space), and
- an object pixel within ``gap_px`` of its pixel lies nearer than the sample by more than the
  depth noise, and by no more than the back's depth (the nearby pixels stand in for the returns the
  sensor dropped), and
- the back's symmetry bounds keep it (:func:`zgrasp.services.planner.hidden_back.
  symmetry_bounds`), which is where a top seen whole says the object ends: the depth is then
  ``bounded_depth_m`` rather than the fixed ``hidden_back_depth_m`` that stands for a back nothing
  bounds.

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.services.planner.field_of_view import grid_camera, pinhole_of_pixels, project, rays


@dataclass(frozen=True)
class ShadowImage:
    """The sensor's image around the object: the pinhole (:func:`zgrasp.services.planner.
    field_of_view.pinhole`), the crop's first (row, column), the nearest return of each pixel of the
    crop (m, ``inf`` none) and the nearest object return within ``gap_px`` of each pixel (m, ``inf``
    none)."""

    camera: np.ndarray
    origin: np.ndarray
    depth: np.ndarray
    object_depth: np.ndarray


def nearest_per_pixel(pixels: np.ndarray, depth: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) image of the least of ``depth`` (m) falling on each pixel of ``pixels`` ((N, 2) row,
    column inside ``shape``); ``inf`` where none falls."""
    image = np.full(shape, np.inf)
    np.minimum.at(image, (pixels[:, 0], pixels[:, 1]), depth)
    return image


def within_rays(flat: np.ndarray, camera: np.ndarray, origin: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Mask of the returns of ``flat`` ((N, 3), sensor frame) whose rays fall on the crop of ``shape``
    from pixel ``origin`` (row, column) of the pinhole ``camera``, half a pixel round it: the ray's
    bounds compared with x and y scaled by z, which costs no division per point."""
    (a, b), (c, d) = camera
    cols = a * (origin[1] + np.array([-0.5, shape[1] - 0.5])) + b
    rows = c * (origin[0] + np.array([-0.5, shape[0] - 0.5])) + d
    z = flat[:, 2]
    mask = (z > 0) & (z < np.inf)
    for k, (lo, hi) in ((0, np.sort(cols)), (1, np.sort(rows))):
        mask &= (flat[:, k] >= lo * z) & (flat[:, k] <= hi * z)
    return mask


def shadow_image(points: np.ndarray, object_index: np.ndarray, gap_px: int, on_grid_tolerance: float,
                 min_on_grid_share: float) -> ShadowImage | None:
    """The :class:`ShadowImage` of a cloud (sensor frame, m; organised (H, W, 3) or unorganised
    (N, 3)) whose object is ``object_index`` (flat rows), cropped to the object's pixels grown by
    ``gap_px`` (no pixel farther out has an object return that near); None when an unorganised
    cloud keeps no pixel grid (``on_grid_tolerance``, ``min_on_grid_share``:
    :func:`zgrasp.services.planner.field_of_view.grid_camera`)."""
    obj = points.reshape(-1, 3)[object_index].astype(float)
    crop = organised_crop(points, object_index, obj, gap_px) if points.ndim == 3 else \
        unorganised_crop(points, obj, gap_px, on_grid_tolerance, min_on_grid_share)
    if crop is None:
        return None
    camera, origin, depth, object_depth = crop
    return ShadowImage(camera, origin, depth, least_within(object_depth, gap_px))


def organised_crop(points: np.ndarray, object_index: np.ndarray, obj: np.ndarray, pad_px: int) -> tuple:
    """(camera, origin, depth, object depth) of :func:`shadow_image` for an organised cloud: each
    pixel's own return (one a pixel), read straight off the image."""
    camera = pinhole_of_pixels(points, object_index)
    obj_pixels = np.column_stack(np.divmod(object_index, points.shape[1]))
    origin, shape = crop_of(obj_pixels, pad_px)
    lo, hi = np.maximum(origin, 0), np.minimum(origin + shape, points.shape[:2])
    depth = np.full(shape, np.inf)
    seen = points[lo[0]:hi[0], lo[1]:hi[1], 2].astype(float)
    depth[lo[0] - origin[0]:hi[0] - origin[0], lo[1] - origin[1]:hi[1] - origin[1]] = \
        np.where(np.isfinite(seen) & (seen > 0), seen, np.inf)
    object_depth = np.full(shape, np.inf)
    object_depth[obj_pixels[:, 0] - origin[0], obj_pixels[:, 1] - origin[1]] = obj[:, 2]
    return camera, origin, depth, object_depth


def unorganised_crop(points: np.ndarray, obj: np.ndarray, pad_px: int, on_grid_tolerance: float,
                     min_on_grid_share: float) -> tuple | None:
    """(camera, origin, depth, object depth) of :func:`shadow_image` for an unorganised cloud, its
    pixel grid found from the object's rays; each pixel's nearest return. None when the rays keep no
    grid."""
    camera = grid_camera(rays(obj), on_grid_tolerance, min_on_grid_share)
    if camera is None:
        return None
    obj_pixels = np.rint(project(camera, obj)).astype(np.int64)
    origin, shape = crop_of(obj_pixels, pad_px)
    flat = points.reshape(-1, 3)
    near = flat[within_rays(flat, camera, origin, shape)].astype(float)
    pixels = np.rint(project(camera, near)).astype(np.int64) - origin
    inside = np.all((pixels >= 0) & (pixels < shape), axis=1)
    depth = nearest_per_pixel(pixels[inside], near[inside, 2], shape)
    return camera, origin, depth, nearest_per_pixel(obj_pixels - origin, obj[:, 2], shape)


def crop_of(pixels: np.ndarray, pad_px: int) -> tuple[np.ndarray, tuple[int, int]]:
    """(first (row, column), shape) of the crop holding ``pixels`` ((N, 2)) grown by ``pad_px``."""
    origin = pixels.min(axis=0) - pad_px
    return origin, tuple(int(v) for v in pixels.max(axis=0) + pad_px - origin + 1)


def least_within(image: np.ndarray, radius_px: int) -> np.ndarray:
    """(H, W) least of ``image`` over the square of ``radius_px`` pixels round each pixel (``inf``
    beyond the border), in two passes of shifted minima (scipy's image filters cost ``grasp plan``
    their import)."""
    out = image
    for axis in (0, 1):
        padded = np.pad(out, [(radius_px, radius_px) if k == axis else (0, 0) for k in (0, 1)],
                        constant_values=np.inf)
        size = image.shape[axis]
        out = np.min([np.take(padded, np.arange(shift, shift + size), axis=axis)
                      for shift in range(2 * radius_px + 1)], axis=0)
    return out


def in_object_shadow(image: ShadowImage, points_sensor: np.ndarray, tolerance_m: np.ndarray | float,
                     depth_m: float) -> np.ndarray:
    """Mask of ``points_sensor`` ((N, 3), sensor frame, m) in the object's shadow (module docstring):
    not seen past in their own pixel, and behind a nearby object return by more than
    ``tolerance_m`` (per point or one for all) and at most ``depth_m``."""
    out = np.zeros(len(points_sensor), bool)
    ahead = np.flatnonzero(points_sensor[:, 2] > 0)
    pixels = np.rint(project(image.camera, points_sensor[ahead])).astype(np.int64) - image.origin
    inside = np.all((pixels >= 0) & (pixels < image.depth.shape), axis=1)
    ahead, pixels = ahead[inside], pixels[inside]
    z = points_sensor[ahead, 2]
    tolerance = np.broadcast_to(np.asarray(tolerance_m, float), (len(points_sensor),))[ahead]
    returned = image.depth[pixels[:, 0], pixels[:, 1]]
    seen_past = np.isfinite(returned) & (returned > z)   # inf: no return, unseen
    surface = image.object_depth[pixels[:, 0], pixels[:, 1]]
    out[ahead] = ~seen_past & (z > surface + tolerance) & (z <= surface + depth_m)
    return out
