"""The wrist depth camera: geometry against analytic depth, intrinsics, range, noise and dropout."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import invert_transform
from zgrasp.services.sim import depth as depthlib
from zgrasp.services.sim.params import SimParams

BOX = (0.05, 0.07, 0.12)  # the library's "box"


def _analytic_box_scene(world, T_obj):
    """Per-pixel analytic depth of the table and the box top for a sensor looking straight down."""
    p = world.params
    fx, fy, cx, cy = depthlib.intrinsics(p)
    H, W = p.camera_height_px, p.camera_width_px
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    T_ws = world.sensor_pose()
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((H, W))], axis=-1)  # optical z = 1
    d = rays @ T_ws[:3, :3].T
    o = T_ws[:3, 3]
    T_ow = invert_transform(T_obj)
    out = {}
    for name, plane_z in (("top", T_obj[2, 3] + BOX[2]), ("table", 0.0)):
        t = (plane_z - o[2]) / d[..., 2]  # depth along the optical axis
        pts = o + d * t[..., None]
        local = pts @ T_ow[:3, :3].T + T_ow[:3, 3]
        inside = (np.abs(local[..., 0]) < BOX[0] / 2) & (np.abs(local[..., 1]) < BOX[1] / 2)
        out[name] = (t, inside)
    return out


@pytest.fixture()
def box_scene(world, view):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 0.3).as_matrix()
    T[:3, 3] = (0.55, 0.08, 0.0)
    info = world.reset("box", pose=T)
    view(world, (0.5, 0.0), 0.6)
    return np.asarray(info.T_world_object)


def test_true_depth_matches_analytic_box_and_table(world, box_scene):
    z = world.render_depth_true()
    a = _analytic_box_scene(world, box_scene)
    t_top, in_top = a["top"]
    # pixels well inside the top face, and table pixels far from the box (no side faces, no shadow)
    core = in_top & np.roll(in_top, 2, 0) & np.roll(in_top, -2, 0) & np.roll(in_top, 2, 1) & np.roll(in_top, -2, 1)
    assert core.sum() > 2000
    assert np.nanmax(np.abs(z[core] - t_top[core])) < 1e-4
    t_tab, _ = a["table"]
    center = np.asarray(box_scene)[:2, 3]
    T_ws = world.sensor_pose()
    fx, fy, cx, cy = depthlib.intrinsics(world.params)
    pc = invert_transform(T_ws) @ np.array([*center, 0.0, 1.0])
    u0, v0 = fx * pc[0] / pc[2] + cx, fy * pc[1] / pc[2] + cy
    uu, vv = np.meshgrid(np.arange(z.shape[1]), np.arange(z.shape[0]))
    far = np.hypot(uu - u0, vv - v0) > 200
    table = far & np.isfinite(z) & (z > 0.35)
    assert table.sum() > 10000
    assert np.max(np.abs(z[table] - t_tab[table])) < 1e-4


def test_pixel_centres_and_principal_point(world, box_scene):
    """The top face's pixels are exactly those whose centre ray (OpenCV convention) hits it."""
    z = world.render_depth_true()
    t_top, in_top = _analytic_box_scene(world, box_scene)["top"]
    seen = np.abs(z - t_top) < 2e-4
    assert in_top.sum() > 2000
    assert (seen ^ in_top).sum() <= 0.002 * in_top.sum() + 4


def expected_axial_sigma(z: np.ndarray, theta: np.ndarray, p: SimParams) -> np.ndarray:
    """The documented noise model from its parameters (Nguyen et al. 2012, the sim README):
    sigma = base + quad (z - ref)^2 + angle / sqrt(z) * theta^2 / (pi/2 - theta)^2, then
    disparity quantisation in steps of z^2 * step_px / (fx * baseline), whose error is uniform."""
    return (p.depth_sigma_base_m + p.depth_sigma_quad_m_per_m2 * (z - p.depth_sigma_ref_m) ** 2
            + p.depth_sigma_angle_m / np.sqrt(z) * theta ** 2 / (np.pi / 2 - theta) ** 2)


def test_noisy_frame_within_noise_model(world, box_scene):
    frame = world.capture()
    p = world.params
    assert frame.depth.shape == (p.camera_height_px, p.camera_width_px) and frame.depth.dtype == np.float32
    fx, fy, cx, cy = depthlib.intrinsics(p)
    assert (frame.fx, frame.fy, frame.cx, frame.cy) == pytest.approx((fx, fy, cx, cy))
    assert frame.stamp == pytest.approx(world.sim_time_s)
    t_top, in_top = _analytic_box_scene(world, box_scene)["top"]
    core = in_top & np.roll(in_top, 3, 0) & np.roll(in_top, -3, 0) & np.roll(in_top, 3, 1) & np.roll(in_top, -3, 1)
    ok = core & np.isfinite(frame.depth)
    # incidence on the horizontal top face, from the pixel rays alone: cos(theta) = |ray . z_world| / |ray|
    H, W = frame.depth.shape
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((H, W))], axis=-1) @ world.sensor_pose()[:3, :3].T
    theta = np.arccos(np.abs(rays[..., 2]) / np.linalg.norm(rays, axis=-1))[ok]
    z = t_top[ok]
    sigma = expected_axial_sigma(z, theta, p)
    quant_step = z ** 2 * p.depth_disparity_step_px / (fx * p.depth_baseline_m)
    expected_std = np.sqrt(np.mean(sigma ** 2 + quant_step ** 2 / 12))
    res = frame.depth[ok].astype(np.float64) - z
    assert ok.sum() > 2000
    assert abs(np.mean(res)) < 0.1 * expected_std                      # unbiased
    assert 0.85 < np.std(res) / expected_std < 1.15, (np.std(res), expected_std)
    assert np.mean(np.abs(res) <= 4 * sigma + quant_step) > 0.995      # Gaussian tails, no outliers
    # well inside the face only random dropout removes returns: its documented probability
    dropped = 1 - ok.sum() / core.sum()
    assert dropped < 10 * p.dropout_random_prob + 3 / core.sum() ** 0.5
    # near the face's edges the depth jump to the table drops returns too
    edge_band = in_top & ~core
    assert np.isnan(frame.depth[edge_band]).mean() > dropped


def test_range_filter_and_no_return_are_nan(world, box_scene):
    frame = world.capture()
    d = frame.depth[np.isfinite(frame.depth)]
    assert d.min() >= world.params.camera_near_m and d.max() <= world.params.camera_far_m
    # the fingers (~0.14 m away) are rendered but filtered: the raw buffer has something nearer than 0.35 m
    z = world.render_depth_true()
    assert np.nanmin(z) < world.params.camera_near_m
    assert np.all(np.isnan(frame.depth[z < world.params.camera_near_m - 0.01]))


def test_same_scene_same_frame_noise_is_seeded(world, box_scene):
    world.reset("box", seed=5)
    a = world.capture().depth
    world.reset("box", seed=5)
    b = world.capture().depth
    np.testing.assert_array_equal(a, b)
    c = world.capture().depth  # the next frame of the same scene draws new noise
    assert not np.array_equal(np.nan_to_num(a), np.nan_to_num(c))


def test_noise_model_units():
    p = SimParams()
    z = np.array([0.5, 1.0, 2.0, 3.0])
    s = depthlib.axial_sigma(z, np.zeros(4), p)
    assert np.all(np.diff(s) > 0) and s[0] == pytest.approx(0.0012 + 0.0019 * 0.01)
    assert depthlib.axial_sigma(np.array([1.0]), np.array([np.deg2rad(80)]), p)[0] > s[1]
    # a plane seen at grazing incidence loses its returns, one facing the sensor keeps them
    H, W = p.camera_height_px, p.camera_width_px
    fx, fy, cx, cy = depthlib.intrinsics(p)
    u = (np.arange(W) - cx) / fx
    rng = np.random.default_rng(0)
    facing = np.full((H, W), 1.0)
    # the plane z + tan(84 deg) x = 1: seen at ~84 deg incidence near the image centre
    steep = np.tile(1.0 / (1.0 + np.tan(np.deg2rad(84)) * u), (H, 1))
    steep[steep <= 0] = np.nan
    f = depthlib.apply_noise(facing, p, rng)
    g = depthlib.apply_noise(steep, p, rng)
    assert np.isfinite(f).mean() > 0.99
    valid = np.isfinite(steep) & (steep > 0.4) & (steep < 2.9)
    assert np.isfinite(g[valid]).mean() < 0.5
    # out of range becomes NaN
    near = depthlib.apply_noise(np.full((4, 4), 0.2), p, rng)
    assert np.all(np.isnan(near))


def test_a_noisy_frame_is_a_wire_array_sent_from_its_own_memory():
    """The sim's depth frames go to the camera from the frame's own memory (``codec.wire_array``),
    the disparity rounding included (done in place)."""
    from zgrasp.common.messages import DepthFrame, encode

    p = SimParams()
    assert p.depth_noise and p.depth_disparity_step_px > 0
    z = np.random.default_rng(3).uniform(0.3, 1.5, size=(12, 16))
    depth = depthlib.apply_noise(z, p, np.random.default_rng(0))
    payload, _ = encode(DepthFrame(depth=depth, fx=50, fy=50, cx=8, cy=6, stamp=0, seq=1))
    assert isinstance(payload, bytearray) and np.shares_memory(np.frombuffer(payload, np.float32), depth)


def test_linearize_inverts_the_projection():
    n, f = 0.02, 4.0
    z = np.array([0.35, 1.0, 3.0])
    d = f * (z - n) / (z * (f - n))  # Vulkan [0, 1] depth of a perspective projection
    np.testing.assert_allclose(depthlib.linearize(d, n, f), z, rtol=1e-12)
    assert np.isnan(depthlib.linearize(np.array([1.0]), n, f)[0])
