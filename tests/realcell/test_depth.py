"""Depth -> cloud on synthetic images: deprojection with known intrinsics and depth scale, the
optical-frame convention, and each filter against what it must do to a hand-made image."""

import numpy as np
import pytest

from zgrasp.common.messages.sensing import CameraIntrinsics
from zgrasp.services.camera.depth import (
    DepthFilters,
    DepthPipeline,
    TemporalFilter,
    decimate,
    deproject,
    fill_holes,
    raw_to_metres,
    spatial_filter,
)
from zgrasp.services.camera.frames import R_BODY_OPTICAL, body_to_optical

INTR = CameraIntrinsics(width_px=8, height_px=6, fx=400.0, fy=380.0, cx=3.2, cy=2.7, depth_scale_m=0.00025)


def test_deprojection_matches_the_pinhole_model_with_the_depth_scale():
    raw = np.full((6, 8), 4000, np.uint16)  # 4000 counts x 0.25 mm = 1.0 m
    raw[2, 5] = 6000
    pts = deproject(raw_to_metres(raw, INTR.depth_scale_m), INTR)
    assert pts.shape == (6, 8, 3) and pts.dtype == np.float32
    z = 6000 * 0.00025
    np.testing.assert_allclose(pts[2, 5], [z * (5 - 3.2) / 400.0, z * (2 - 2.7) / 380.0, z], rtol=1e-6)
    np.testing.assert_allclose(pts[0, 0], [(0 - 3.2) / 400.0, (0 - 2.7) / 380.0, 1.0], rtol=1e-6)


def test_optical_frame_x_right_y_down_z_forward():
    pts = deproject(np.ones((6, 8), np.float32), INTR)
    assert pts[3, 7, 0] > 0 and pts[3, 0, 0] < 0  # right of the centre: +x
    assert pts[5, 3, 1] > 0 and pts[0, 3, 1] < 0  # below the centre: +y
    assert np.all(pts[..., 2] > 0)
    # a ROS body frame (x forward, z up) looking the same way: its x is the optical z
    T = body_to_optical(np.eye(4))
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [1, 0, 0])  # optical z = body x (forward)
    np.testing.assert_allclose(T[:3, :3] @ [0, 1, 0], [0, 0, -1])  # optical y (down) = -body z
    assert np.isclose(np.linalg.det(R_BODY_OPTICAL), 1.0)


def test_zero_out_of_range_and_mismatched_sizes():
    raw = np.array([[0, 400, 40000]], np.uint16)
    z = raw_to_metres(raw, 0.001, min_range_m=0.1, max_range_m=10.0)
    assert np.isnan(z[0, 0]) and z[0, 1] == np.float32(0.4) and np.isnan(z[0, 2])
    with pytest.raises(ValueError, match="intrinsics are for 6x8"):
        deproject(np.ones((5, 8), np.float32), INTR)


def test_decimation_takes_block_medians_and_keeps_pixel_centres():
    d = np.arange(36, dtype=np.float32).reshape(6, 6)
    d[0, 0] = np.nan
    intr = INTR.model_copy(update={"width_px": 6, "height_px": 6})
    out, small = decimate(d, intr, 2)
    assert out.shape == (3, 3)
    assert out[0, 0] == np.median([1, 6, 7]) and out[2, 2] == np.median([28, 29, 34, 35])
    assert (small.width_px, small.height_px, small.fx) == (3, 3, 200.0)
    # the centre of big pixel (u=2.5 between 2 and 3) is small pixel 1's centre: same ray
    assert np.isclose((1 - small.cx) / small.fx, (2.5 - intr.cx) / intr.fx)


def test_spatial_filter_smooths_noise_but_keeps_an_edge():
    rng = np.random.default_rng(0)
    d = np.where(np.arange(40)[None, :] < 20, 0.5, 0.8).astype(np.float32) * np.ones((30, 1), np.float32)
    noisy = d + rng.normal(0, 0.002, d.shape).astype(np.float32)
    out = spatial_filter(noisy, alpha=0.5, delta_m=0.02, iterations=2)
    assert np.std(out[:, 2:18] - 0.5) < 0.6 * np.std(noisy[:, 2:18] - 0.5)
    assert np.all(np.abs(out[:, 19] - 0.5) < 0.01) and np.all(np.abs(out[:, 20] - 0.8) < 0.01)
    holed = noisy.copy()
    holed[5, 5] = np.nan
    assert np.isnan(spatial_filter(holed, 0.5, 0.02, 1)[5, 5])


def test_temporal_filter_averages_and_keeps_lost_pixels_for_persistence_frames():
    f = TemporalFilter(alpha=0.5, delta_m=0.05, persistence_frames=1)
    a = np.full((2, 2), 1.0, np.float32)
    f(a)
    b = a + np.float32(0.02)
    b[0, 0] = np.nan
    b[1, 1] = 2.0  # a jump: taken as is
    out = f(b)
    assert out[0, 1] == pytest.approx(1.01) and out[0, 0] == 1.0 and out[1, 1] == 2.0
    lost_again = f(np.full((2, 2), np.nan, np.float32))
    assert np.isnan(lost_again[0, 0]) and lost_again[0, 1] == pytest.approx(1.01)


def test_hole_filling_modes():
    d = np.array([[1.0, np.nan, 3.0], [np.nan, 5.0, 6.0]], np.float32)
    np.testing.assert_array_equal(fill_holes(d, "fill_from_left"), [[1, 1, 3], [np.nan, 5, 6]])
    np.testing.assert_array_equal(fill_holes(d, "farthest_from_around"), [[1, 5, 3], [5, 5, 6]])
    np.testing.assert_array_equal(fill_holes(d, "nearest_from_around"), [[1, 1, 3], [1, 5, 6]])
    assert fill_holes(d, "none") is d


def test_pipeline_applies_range_decimation_and_deprojects_with_the_new_intrinsics():
    raw = np.full((6, 8), 2000, np.uint16)  # 0.5 m
    pipe = DepthPipeline(DepthFilters(min_range_m=0.1, max_range_m=2.0, decimation_factor=2))
    pts, intr = pipe(raw, INTR)
    assert pts.shape == (3, 4, 3) and intr.width_px == 4
    np.testing.assert_allclose(pts[..., 2], 0.5)
    np.testing.assert_allclose(pts[1, 2, 0], 0.5 * (2 - intr.cx) / intr.fx, rtol=1e-6)
