"""Depth image -> point cloud, pure numpy: raw counts to metres, the usual depth filters,
and the back-projection into the sensor optical frame (z forward, x right, y down).

Every function takes and returns plain arrays: depth in metres as float32 (H, W) with NaN where
there is no return, and a :class:`CameraIntrinsics` for the image it belongs to. The filters
follow the behaviour of the RealSense SDK's post-processing blocks (decimation, edge-preserving
spatial, temporal, hole filling) so that every sensor backend, and a replayed raw depth image,
goes through the same tested code.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.messages.codec import wire_array
from zgrasp.common.messages.sensing import CameraIntrinsics

HoleFilling = Literal["none", "fill_from_left", "farthest_from_around", "nearest_from_around"]


def depth_to_points(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Back-project a depth image (m along optical z) to (H, W, 3) optical-frame points; NaN stays NaN.

    Pixel (u, v) at depth z: x = z (u - cx) / fx, y = z (v - cy) / fy (u right, v down).
    """
    h, w = depth.shape
    u = (np.arange(w, dtype=np.float32) - np.float32(cx)) / np.float32(fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(cy)) / np.float32(fy)
    z = depth.astype(np.float32, copy=False)
    # written straight into a wire array: the cloud is published without another copy of its points
    return np.stack([z * u[None, :], z * v[:, None], z], axis=-1, out=wire_array((h, w, 3), np.float32))


def raw_to_metres(raw: np.ndarray, depth_scale_m: float, min_range_m: float = 0.0,
                  max_range_m: float = np.inf) -> np.ndarray:
    """Raw depth counts (e.g. uint16, 0 = no return) times ``depth_scale_m`` -> float32 metres,
    NaN for 0, non-finite and out-of-range values."""
    z = raw.astype(np.float32) * np.float32(depth_scale_m)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(z) | (z <= 0) | (z < min_range_m) | (z > max_range_m)
    z[bad] = np.nan
    return z


def deproject(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H, W, 3) float32 optical-frame points of a metric depth image taken with ``intrinsics``."""
    if depth_m.shape != (intrinsics.height_px, intrinsics.width_px):
        raise ValueError(f"depth image is {depth_m.shape}, intrinsics are for "
                         f"{intrinsics.height_px}x{intrinsics.width_px}")
    return depth_to_points(depth_m, intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)


def decimate(depth_m: np.ndarray, intrinsics: CameraIntrinsics, factor: int) -> tuple[np.ndarray, CameraIntrinsics]:
    """Median of the valid pixels of each ``factor`` x ``factor`` block, and the intrinsics of the
    smaller image (pixel centres kept: c' = (c + 0.5) / factor - 0.5, f' = f / factor)."""
    if factor == 1:
        return depth_m, intrinsics
    h, w = (s // factor for s in depth_m.shape)
    blocks = depth_m[:h * factor, :w * factor].reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    blocks = np.sort(blocks, axis=-1)  # NaN sort last: the valid values come first
    n = np.count_nonzero(~np.isnan(blocks), axis=-1)[..., None]
    lo = np.take_along_axis(blocks, np.maximum(n - 1, 0) // 2, axis=-1)  # median of the n valid values
    hi = np.take_along_axis(blocks, np.minimum(n // 2, blocks.shape[-1] - 1), axis=-1)
    out = (0.5 * (lo + hi))[..., 0].astype(np.float32)  # NaN where the block has no valid pixel
    scaled = intrinsics.model_copy(update={
        "width_px": w, "height_px": h, "fx": intrinsics.fx / factor, "fy": intrinsics.fy / factor,
        "cx": (intrinsics.cx + 0.5) / factor - 0.5, "cy": (intrinsics.cy + 0.5) / factor - 0.5})
    return out, scaled


def spatial_filter(depth_m: np.ndarray, alpha: float, delta_m: float, iterations: int) -> np.ndarray:
    """Edge-preserving smoothing: recursive exponential averaging along rows then columns, both
    ways, that stops at jumps larger than ``delta_m`` and never crosses a hole."""
    out = depth_m.astype(np.float32, copy=True)
    for _ in range(iterations):
        cols = np.ascontiguousarray(out.T)  # along each row: the image's columns are contiguous rows here
        _recursive_pass(cols, alpha, delta_m)
        out = np.ascontiguousarray(cols.T)
        _recursive_pass(out, alpha, delta_m)  # along each column
    return out


def _recursive_pass(a: np.ndarray, alpha: float, delta_m: float) -> None:
    """Forward then backward exponential averaging over the rows of ``a`` (in place)."""
    a32 = np.float32(alpha)
    with np.errstate(invalid="ignore"):
        for order in (range(1, len(a)), range(len(a) - 2, -1, -1)):
            step = -1 if order.step == 1 else 1
            for j in order:
                prev, cur = a[j + step], a[j]
                near = np.abs(cur - prev) < delta_m  # False where either is NaN
                np.copyto(cur, cur * a32 + prev * (1 - a32), where=near)


class TemporalFilter:
    """Per-pixel exponential average over frames, reset on jumps over ``delta_m``; a pixel that
    loses its return keeps its last value for up to ``persistence_frames`` frames."""

    def __init__(self, alpha: float, delta_m: float, persistence_frames: int):
        self.alpha, self.delta_m, self.persistence_frames = alpha, delta_m, persistence_frames
        self._prev: np.ndarray | None = None
        self._missing: np.ndarray | None = None

    def __call__(self, depth_m: np.ndarray) -> np.ndarray:
        cur = depth_m.astype(np.float32, copy=False)
        if self._prev is None or self._prev.shape != cur.shape:
            self._prev, self._missing = cur.copy(), np.zeros(cur.shape, np.int32)
            return cur.copy()
        prev = self._prev
        with np.errstate(invalid="ignore"):
            near = np.abs(cur - prev) < self.delta_m
        out = np.where(near, self.alpha * cur + (1 - self.alpha) * prev, cur).astype(np.float32)
        lost = np.isnan(cur)
        self._missing = np.where(lost, self._missing + 1, 0)
        keep = lost & ~np.isnan(prev) & (self._missing <= self.persistence_frames)
        out[keep] = prev[keep]
        self._prev = out.copy()
        return out


def fill_holes(depth_m: np.ndarray, mode: HoleFilling) -> np.ndarray:
    """Fill NaN pixels: from the nearest valid pixel on their left, or from the farthest / nearest
    of their four valid neighbours (one pass, as the RealSense hole-filling block)."""
    if mode == "none":
        return depth_m
    if mode == "fill_from_left":
        h, w = depth_m.shape
        idx = np.where(np.isnan(depth_m), 0, np.arange(w)[None, :])
        np.maximum.accumulate(idx, axis=1, out=idx)
        filled = depth_m[np.arange(h)[:, None], idx]
        return np.where(np.isnan(depth_m), filled, depth_m).astype(np.float32)
    padded = np.pad(depth_m, 1, constant_values=np.nan)
    around = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        pick = np.nanmax(around, axis=0) if mode == "farthest_from_around" else np.nanmin(around, axis=0)
    return np.where(np.isnan(depth_m), pick, depth_m).astype(np.float32)


class DepthFilters(BaseModel):
    """The depth post-processing every sensor backend applies, in this order."""

    model_config = ConfigDict(extra="forbid")

    min_range_m: float = Field(0.1, ge=0.0, description="closer returns are dropped")
    max_range_m: float = Field(2.0, gt=0.0, description="farther returns are dropped")
    decimation_factor: int = Field(1, ge=1, le=8, description="median of factor x factor blocks (1 = off)")
    spatial_enabled: bool = False
    spatial_alpha: float = Field(0.5, gt=0.0, le=1.0, description="weight of the current pixel")
    spatial_delta_m: float = Field(0.02, gt=0.0, description="jumps above this are edges, not smoothed")
    spatial_iterations: int = Field(2, ge=1, le=5)
    temporal_enabled: bool = False
    temporal_alpha: float = Field(0.4, gt=0.0, le=1.0, description="weight of the current frame")
    temporal_delta_m: float = Field(0.02, gt=0.0)
    temporal_persistence_frames: int = Field(2, ge=0, description="frames a lost pixel keeps its last depth")
    hole_filling: HoleFilling = "none"


class DepthPipeline:
    """Raw depth -> filtered metric depth -> optical-frame cloud, with the intrinsics of the output."""

    def __init__(self, filters: DepthFilters):
        self.filters = filters
        self._temporal = TemporalFilter(filters.temporal_alpha, filters.temporal_delta_m,
                                        filters.temporal_persistence_frames) if filters.temporal_enabled else None

    def __call__(self, raw: np.ndarray, intrinsics: CameraIntrinsics) -> tuple[np.ndarray, CameraIntrinsics]:
        f = self.filters
        depth = raw_to_metres(raw, intrinsics.depth_scale_m, f.min_range_m, f.max_range_m)
        depth, intrinsics = decimate(depth, intrinsics, f.decimation_factor)
        if f.spatial_enabled:
            depth = spatial_filter(depth, f.spatial_alpha, f.spatial_delta_m, f.spatial_iterations)
        if self._temporal is not None:
            depth = self._temporal(depth)
        depth = fill_holes(depth, f.hole_filling)
        return deproject(depth, intrinsics), intrinsics
