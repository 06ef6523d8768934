"""A synthetic depth view the test computes itself: an upright box on the table (z = 0), seen
from above by a pinhole camera, by exact ray-box and ray-plane intersection."""

import numpy as np

from zgrasp.common.geometry import invert_transform, look_at, transform_points

BOX_MIN_M = np.array([0.525, -0.03, 0.0])
BOX_MAX_M = np.array([0.575, 0.03, 0.10])


def _ray_box(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin, tmax = np.nanmax(np.minimum(t1, t2), axis=1), np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)


def box_view(width_px: int = 160, height_px: int = 120, f_px: float = 150.0) -> tuple[np.ndarray, np.ndarray]:
    """(points (H, W, 3) float32 in the optical frame, T_world_sensor)."""
    T = look_at(np.array([0.35, 0.0, 0.45]), np.array([0.55, 0.0, 0.03]), np.array([1.0, 0.0, 0.0]))
    u, v = np.meshgrid(np.arange(width_px), np.arange(height_px))
    rays = np.stack([(u - width_px / 2) / f_px, (v - height_px / 2) / f_px, np.ones_like(u, float)], -1).reshape(-1, 3)
    d = rays @ T[:3, :3].T
    o = np.broadcast_to(T[:3, 3], d.shape)
    with np.errstate(divide="ignore"):
        t_table = np.where(d[:, 2] < 0, -o[:, 2] / d[:, 2], np.inf)
    t = np.minimum(_ray_box(o, d, BOX_MIN_M, BOX_MAX_M), t_table)
    pts = transform_points(invert_transform(T), o + np.where(np.isfinite(t), t, 0.0)[:, None] * d)
    pts[~np.isfinite(t)] = np.nan
    return pts.reshape(height_px, width_px, 3).astype(np.float32), T
