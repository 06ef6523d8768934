"""What the sensor's field of view cuts off: the image's border and the near range (for the ``multi_approach`` planner).

The camera sees only its field of view. A tall or long object near the edge of the view runs out
of the image: its cloud ends at the image's border, though the object goes on beyond it (a cereal
box's far top edge above the top of the image). Every step from D on takes the cloud for the whole
object, so a hand sized to what is left closes its far finger onto the part the camera cut off.

Beyond the border is unseen, like the space behind the object. When the object's pixels touch the
border, a grasp with an open finger beyond the border, next to where the object meets it
(projected into the image), may close on the unseen part and is refused; the other grasps of the
same view stand (organised clouds only: an unorganised cloud has no image).

A depth sensor also returns nothing nearer than its minimum range (step A's distance filter cuts
there too). Seen from close, a tall object's top is nearer than that: its cloud ends at the range,
a rim of points at that depth, and the object goes on toward the camera unseen. When the object
has such a rim, a grasp with any part of the open hand nearer than the range, seen from the camera
within a pad of the rim's rays (where the object may go on), is refused the same way; this works
on unorganised clouds too. From closer still the whole object is nearer than the range: step A
finds the table and nothing on it, but where the table should be seen a hole of pixels returns
nothing (:func:`largest_unseen_table_hole`; an unorganised cloud of the valid pixels alone is first
put back on its image, :func:`organised_from_rays`). Pure numpy (scipy's KD-tree for the rays, its image
labelling for the hole).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from zgrasp.services.planner.plane import Plane


def has_return(flat: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``flat`` ((N, 3), sensor frame) that are returns: finite, in front of the sensor."""
    return (flat[:, 2] > 0) & np.isfinite(flat).all(axis=1)   # NaN, inf: no return


def pinhole(points: np.ndarray, max_fit_points: int = 2000) -> np.ndarray:
    """(2, 2) pinhole of the organised cloud ``points`` ((H, W, 3), sensor frame, m), fitted by least
    squares to its valid pixels: rows (a, b), (c, d) with x / z = a * column + b, y / z = c * row + d
    (a = 1 / fx, b = -cx / fx; c = 1 / fy, d = -cy / fy)."""
    flat = points.reshape(-1, 3)
    return pinhole_of_pixels(points, np.flatnonzero(has_return(flat)), max_fit_points)


def pinhole_of_pixels(points: np.ndarray, pixel_index: np.ndarray, max_fit_points: int = 2000) -> np.ndarray:
    """:func:`pinhole` of the organised cloud ``points`` fitted to the valid pixels ``pixel_index``
    (flat indices; evenly strided to ``max_fit_points``) alone: an object's pixels need no pass
    over the whole image."""
    width = points.shape[1]
    flat = points.reshape(-1, 3)
    valid = pixel_index[::max(1, len(pixel_index) // max_fit_points)]
    rows, cols = np.divmod(valid, width)
    ones = np.ones(len(valid))
    fit = lambda pixel, ratio: np.linalg.lstsq(np.column_stack([pixel, ones]), ratio, rcond=None)[0]  # noqa: E731
    return np.stack([fit(cols, flat[valid, 0] / flat[valid, 2]), fit(rows, flat[valid, 1] / flat[valid, 2])])


def project(camera: np.ndarray, points_sensor: np.ndarray) -> np.ndarray:
    """(N, 2) pixel (row, column) of ``points_sensor`` ((N, 3), optical frame, m, z > 0) in the
    :func:`pinhole` ``camera``."""
    z = points_sensor[:, 2]
    col = (points_sensor[:, 0] / z - camera[0, 1]) / camera[0, 0]
    row = (points_sensor[:, 1] / z - camera[1, 1]) / camera[1, 0]
    return np.column_stack([row, col])


def border_sides(pixel_index: np.ndarray, shape: tuple[int, int], margin_px: int
                 ) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """For each side of an image of ``shape`` (H, W) (top, bottom, left, right): the mask of the flat
    ``pixel_index`` within ``margin_px`` of it, and their coordinate along it (column, or row)."""
    height, width = shape
    rows, cols = np.divmod(pixel_index, width)
    return ((rows < margin_px, cols), (rows >= height - margin_px, cols),
            (cols < margin_px, rows), (cols >= width - margin_px, rows))


def pixels_at_border(pixel_index: np.ndarray, shape: tuple[int, int], margin_px: int) -> int:
    """How many of the flat ``pixel_index`` (into an image of ``shape`` (H, W)) lie within
    ``margin_px`` pixels of the image's border."""
    sides = border_sides(pixel_index, shape, margin_px)
    return int(np.count_nonzero(np.logical_or.reduce([at for at, _ in sides])))


def border_spans(pixel_index: np.ndarray, shape: tuple[int, int], margin_px: int) -> np.ndarray:
    """(4, 2) span, along each side of an image of ``shape`` (H, W) (top, bottom, left, right), of
    the flat ``pixel_index`` within ``margin_px`` of that side: [first, last] column (top, bottom)
    or row (left, right); [inf, -inf] where none is."""
    return np.array([[along[at].min(), along[at].max()] if at.any() else [np.inf, -np.inf]
                     for at, along in border_sides(pixel_index, shape, margin_px)], float)


def beyond_border_spans(camera: np.ndarray, shape: tuple[int, int], spans: np.ndarray, pad_px: float,
                        points_sensor: np.ndarray) -> bool:
    """Whether any of ``points_sensor`` ((N, 3), optical frame, m) is behind the camera, or projects
    beyond a side of the image of ``shape`` (H, W) within ``pad_px`` of that side's span
    (:func:`border_spans`) of the object: where the object runs on beyond the border."""
    if np.any(points_sensor[:, 2] <= 0):
        return True
    row, col = project(camera, points_sensor).T
    height, width = shape
    beyond = ((row < -0.5, col), (row > height - 0.5, col), (col < -0.5, row), (col > width - 0.5, row))
    return any(bool(np.any(out & (along >= lo - pad_px) & (along <= hi + pad_px)))
               for (out, along), (lo, hi) in zip(beyond, spans))


def near_range_rim(points_sensor: np.ndarray, min_range_m: float, band_m: float) -> np.ndarray:
    """The object's points (``(N, 3)``, optical frame, m) within ``band_m`` beyond the nearest depth
    (optical z) the sensor returns: where the object may go on nearer, unseen."""
    return points_sensor[points_sensor[:, 2] <= min_range_m + band_m]


def facing_up_share(normals: np.ndarray, up: np.ndarray, min_cos: float) -> float:
    """Share of the unit ``normals`` ((N, 3), unsigned) within acos(``min_cos``) of ``up`` either
    way: a rim on a top face (the face goes on level beyond the range) rather than on a wall (the
    object goes on up toward the camera)."""
    return float(np.mean(np.abs(normals @ up) >= min_cos)) if len(normals) else 0.0


def rays(points_sensor: np.ndarray) -> np.ndarray:
    """(N, 2) ray of each of ``points_sensor`` ((N, 3), optical frame, z > 0): (x / z, y / z)."""
    return points_sensor[:, :2] / points_sensor[:, 2:3]


def near_the_rim(rim_rays: cKDTree, min_range_m: float, band_m: float, pad_m: float,
                 points_sensor: np.ndarray) -> np.ndarray:
    """Mask of ``points_sensor`` ((N, 3), optical frame, m) nearer than ``min_range_m`` + ``band_m``
    (or at or behind the camera) on a ray within ``pad_m`` (measured at the minimum range) of a ray
    of the :func:`near_range_rim` (``rim_rays``: a KD-tree of their :func:`rays`)."""
    z = points_sensor[:, 2]
    near = z < min_range_m + band_m
    ahead = near & (z > 0)
    if ahead.any():
        distance, _ = rim_rays.query(rays(points_sensor[ahead]), distance_upper_bound=pad_m / min_range_m)
        near[ahead] = np.isfinite(distance)
    return near


def seen_past(camera: np.ndarray, depth: np.ndarray, points_sensor: np.ndarray) -> np.ndarray:
    """Mask of ``points_sensor`` ((N, 3), optical frame, m) in free space the sensor saw: in front of
    the camera, projecting (:func:`project`, the :func:`pinhole` ``camera``) into the image whose
    ``depth`` ((H, W), m, NaN = no return) has a return farther than the point there."""
    out = np.zeros(len(points_sensor), bool)
    ahead = np.flatnonzero(points_sensor[:, 2] > 0)
    pixel = np.rint(project(camera, points_sensor[ahead])).astype(np.int64)
    inside = (pixel[:, 0] >= 0) & (pixel[:, 0] < depth.shape[0]) & (pixel[:, 1] >= 0) & (pixel[:, 1] < depth.shape[1])
    ahead, pixel = ahead[inside], pixel[inside]
    returned = depth[pixel[:, 0], pixel[:, 1]]
    out[ahead] = np.isfinite(returned) & (returned > points_sensor[ahead, 2])   # NaN, inf: no return, unseen
    return out


def grid_axis(ratios: np.ndarray, on_grid_tolerance: float, min_on_grid_share: float) -> tuple[float, float] | None:
    """(pitch, least) of the ray ratios ``ratios`` (x / z or y / z) of an unorganised cloud that kept
    its sensor's grid (the valid pixels alone): the pitch between neighbouring columns or rows is
    the median step between consecutive distinct values, taken when at least ``min_on_grid_share``
    of the ratios lie within ``on_grid_tolerance`` (in pixels) of a whole number of pitches from the
    least ratio; else None (no grid)."""
    values = np.sort(ratios)
    span = float(values[-1] - values[0]) if len(values) else 0.0
    steps = np.diff(values)
    steps = steps[steps > 1e-6 * span]
    if span <= 0 or len(steps) == 0:
        return None
    pitch, least = float(np.median(steps)), float(values[0])
    offset = (ratios - least) / pitch
    on_grid = np.abs(offset - np.round(offset)) <= on_grid_tolerance
    return (pitch, least) if on_grid.mean() >= min_on_grid_share else None


def grid_camera(ratios: np.ndarray, on_grid_tolerance: float, min_on_grid_share: float) -> np.ndarray | None:
    """(2, 2) :func:`pinhole` of a sensor from the rays ``ratios`` ((N, 2) x / z, y / z) of some of its
    pixels, which keep its grid (:func:`grid_axis` of each): rows (pitch, least), x / z = pitch *
    column + least; None when they keep none."""
    axes = [grid_axis(ratios[:, k], on_grid_tolerance, min_on_grid_share) for k in (0, 1)]
    return None if None in axes else np.array(axes)


def organised_from_rays(points: np.ndarray, max_pixels: int, on_grid_tolerance: float,
                        min_on_grid_share: float) -> tuple[np.ndarray, np.ndarray] | None:
    """An unorganised cloud ``points`` ((N, 3), sensor frame, the valid pixels of a pinhole sensor
    alone, in any order) put back on its image: ((H, W, 3) cloud with NaN where nothing returned,
    its :func:`pinhole` camera), the image spanning the returns' rays; None when the rays keep no
    grid (:func:`grid_axis`) or the image would exceed ``max_pixels``."""
    valid = points[has_return(points)]
    if len(valid) < 3:
        return None
    ratios = rays(valid)
    camera = grid_camera(ratios, on_grid_tolerance, min_on_grid_share)
    if camera is None:
        return None
    index = np.round((ratios - camera[:, 1]) / camera[:, 0]).astype(np.int64)   # (column, row)
    width, height = (int(v) + 1 for v in index.max(axis=0))
    if width * height > max_pixels:
        return None
    image = np.full((height, width, 3), np.nan, valid.dtype)
    image[index[:, 1], index[:, 0]] = valid
    return image, camera


def image_rays(camera: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) ray of every pixel of an image of ``shape`` in the :func:`pinhole` ``camera``, with z = 1."""
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    return np.stack([camera[0, 0] * cols + camera[0, 1], camera[1, 0] * rows + camera[1, 1], np.ones(shape)], axis=-1)


def largest_unseen_table_hole(points: np.ndarray, camera: np.ndarray, table: Plane, min_range_m: float,
                              max_range_m: float, min_incidence_cos: float, band_m: float) -> tuple[int, int]:
    """(pixels of the largest hole, pixels expected on the table) of the organised cloud ``points``
    ((H, W, 3), sensor frame, NaN = no return). A pixel is expected on the table when its ray meets
    the ``table`` plane (sensor frame) at a depth within the sensor's range, no more
    than acos(``min_incidence_cos``) off the table's normal (at grazing angles a sensor returns
    nothing off a bare table) and no farther than the farthest return on the table (within ``band_m``
    of the plane: beyond the table's far edge nothing returns); a hole is a 4-connected set of those
    that return nothing. Dropouts are scattered pixels; a hole of many is something nearer than the
    range, between the camera and the table."""
    rays_ = image_rays(camera, points.shape[:2])
    norms = np.linalg.norm(rays_, axis=-1)
    along = rays_ @ np.asarray(table.normal, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(along < 0, -table.offset / along, np.nan)
        on_table = np.abs(table.signed_distance(points)) <= band_m
    seen = points[..., 2][on_table]
    farthest = float(seen.max()) if len(seen) else -np.inf
    expected = ((depth >= min_range_m) & (depth <= min(max_range_m, farthest))
                & (-along >= min_incidence_cos * norms))
    from scipy.ndimage import label  # here, not at the top: importing it costs `grasp plan` start-up, and few plans get here

    z = points[..., 2]
    holes, count = label(expected & ~(np.isfinite(z) & (z > 0)))
    largest = int(np.bincount(holes.ravel())[1:].max()) if count else 0
    return largest, int(expected.sum())
