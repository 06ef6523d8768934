"""Depth images: from SAPIEN's depth buffer to metres, and a Kinect/Xtion-like noise model.

Pure numpy, no sapien: the buffer maths and the noise model are testable on their own.

Noise (Nguyen, Izadi, Lovell 2012, "Modeling Kinect sensor noise"): axial sigma
``base + quad (z - ref)^2 + angle / sqrt(z) * theta^2 / (pi/2 - theta)^2`` for incidence angle theta,
then structured-light disparity quantisation, then missing returns: at grazing incidence (ramping
from ``dropout_grazing_start_deg`` to certain at ``dropout_grazing_full_deg``), at depth edges
(with probability ``dropout_edge_prob``) and at random; finally everything outside the sensor
range [near, far] becomes NaN.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.messages.codec import wire_copy
from zgrasp.services.sim.params import SimParams


def intrinsics(params: SimParams) -> tuple[float, float, float, float]:
    """``(fx, fy, cx, cy)`` in pixels; pixel (u, v) integer indices are pixel centres (OpenCV)."""
    w, h = params.camera_width_px, params.camera_height_px
    fx = (w / 2.0) / np.tan(np.deg2rad(params.camera_hfov_deg) / 2.0)
    return fx, fx, (w - 1) / 2.0, (h - 1) / 2.0


def vfov_rad(params: SimParams) -> float:
    fx, fy, _, _ = intrinsics(params)
    return 2.0 * np.arctan((params.camera_height_px / 2.0) / fy)


def linearize(buffer: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Optical-frame z (m) from a [0, 1] perspective depth buffer; NaN where nothing was drawn."""
    d = np.asarray(buffer, dtype=np.float64)
    z = (near_m * far_m) / (far_m - d * (far_m - near_m))
    z[d >= 1.0] = np.nan
    return z


def incidence_angle(z: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Angle (rad, float32) between each pixel's viewing ray and its surface normal (NaN where unknown).

    With P = z (a, b, 1), a = (u - cx) / fx, b = (v - cy) / fy, the normal dP/du x dP/dv is parallel
    to n = (-fx z_u, -fy z_v, fx a z_u + fy b z_v + z), and n . (a, b, 1) = z, so
    cos(theta) = z / (|n| |(a, b, 1)|), with z_u, z_v central differences of the depth image.
    """
    h, w = z.shape
    z = np.asarray(z, dtype=np.float32)
    a = ((np.arange(w, dtype=np.float32) - cx) / fx)[None, :]
    b = ((np.arange(h, dtype=np.float32) - cy) / fy)[:, None]
    zu = np.full((h, w), np.nan, np.float32)
    zv = np.full((h, w), np.nan, np.float32)
    zu[:, 1:-1] = (z[:, 2:] - z[:, :-2]) * np.float32(0.5 * fx)  # fx * dz/du
    zv[1:-1] = (z[2:] - z[:-2]) * np.float32(0.5 * fy)  # fy * dz/dv
    nz = a * zu + b * zv + z
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = z / np.sqrt((zu * zu + zv * zv + nz * nz) * (a * a + b * b + 1.0))
    return np.arccos(np.clip(cos, 0.0, 1.0))


def edge_mask(z: np.ndarray, jump_m: float, jump_per_m: float) -> np.ndarray:
    """Pixels next to a depth discontinuity (or next to a missing return)."""
    zz = np.where(np.isfinite(z), z, np.float32(np.inf)).astype(np.float32, copy=False)
    jump_m, jump_per_m = np.float32(jump_m), np.float32(jump_per_m)
    edge = np.zeros(z.shape, dtype=bool)
    for a, b, ea, eb in ((zz[:-1], zz[1:], edge[:-1], edge[1:]), (zz[:, :-1], zz[:, 1:], edge[:, :-1], edge[:, 1:])):
        with np.errstate(invalid="ignore"):
            jump = ~(np.abs(a - b) <= jump_m + jump_per_m * np.minimum(a, b))
        ea |= jump
        eb |= jump
    return edge & np.isfinite(z)


def axial_sigma(z: np.ndarray, theta: np.ndarray, params: SimParams) -> np.ndarray:
    """Nguyen et al.'s axial standard deviation (m) at depth z (m) and incidence theta (rad)."""
    p = params
    th = np.nan_to_num(np.minimum(theta, np.float32(np.deg2rad(89.0))), nan=0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = th / (np.float32(np.pi / 2) - th)
        angle_term = np.float32(p.depth_sigma_angle_m) / np.sqrt(np.maximum(z, np.float32(1e-3))) * r * r
    dz = z - np.float32(p.depth_sigma_ref_m)
    return np.float32(p.depth_sigma_base_m) + np.float32(p.depth_sigma_quad_m_per_m2) * dz * dz + angle_term


def apply_noise(z_true: np.ndarray, params: SimParams, rng: np.random.Generator) -> np.ndarray:
    """A sensor reading of the true depth ``z_true`` (NaN = no surface) as float32 metres."""
    p = params
    fx, fy, cx, cy = intrinsics(p)
    z = wire_copy(np.asarray(z_true), np.float32)   # the frame is sent from this memory (codec.wire_array)
    valid = np.isfinite(z)
    if p.depth_noise:
        z_clean = z.copy()
        theta = incidence_angle(z, fx, fy, cx, cy)
        sigma = axial_sigma(z, theta, p).astype(np.float32)
        z += rng.standard_normal(z.shape, dtype=np.float32) * np.where(valid, sigma, np.float32(0))
        if p.depth_disparity_step_px > 0:
            k = np.float32(fx * p.depth_baseline_m / p.depth_disparity_step_px)  # disparity in steps = k / z
            with np.errstate(invalid="ignore", divide="ignore"):
                np.divide(k, np.round(k / z), out=z)
        # one uniform draw per pixel against the combined chance of no return
        lo, hi = np.deg2rad(p.dropout_grazing_start_deg), np.deg2rad(p.dropout_grazing_full_deg)
        th = np.nan_to_num(theta, nan=0.0)
        p_graze = np.clip((th - lo) / (hi - lo), 0.0, 1.0) if hi > lo else (th >= hi).astype(np.float32)
        edge = edge_mask(z_clean, p.dropout_edge_jump_m, p.dropout_edge_jump_per_m)
        keep = (1.0 - p_graze) * np.where(edge, np.float32(1.0 - p.dropout_edge_prob), np.float32(1.0))
        keep *= np.float32(1.0 - p.dropout_random_prob)
        z[rng.random(z.shape, dtype=np.float32) >= keep] = np.nan
    with np.errstate(invalid="ignore"):
        z[~((z >= p.camera_near_m) & (z <= p.camera_far_m))] = np.nan
    return z
