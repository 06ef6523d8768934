"""The two depth renderers (``depth_renderer = "raycast" | "sapien"``) see the same scene alike.

Two real SAPIEN worlds, one per renderer, put in the same state (object at a seeded pose, the arm
at the executive's survey view or over the object, the fingers open or half closed). Both draw
the same triangles -- the ray caster reads SAPIEN's own render shapes -- so away from silhouettes
they can differ only by the float32 depth buffer's resolution, a few micrometres at 1 m
(dz = z^2 (far - near) / (near far) 2^-24 for near 0.02 m, far 4 m); at a silhouette a pixel
centre lying on a triangle edge may fall on either side in rasterisation and in the ray test.
Hence: the noise-free depths agree within 0.1 mm on >= 99.9 % of the pixels both draw, and the
sensor's valid-pixel masks (noise off) differ only on pixels at a depth edge. With the noise on,
the same seeds draw the same noise: the frames agree within one disparity step (~1 mm here) plus
0.1 mm wherever both have a return.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.geometry import look_at
from zgrasp.services.executive.params import load_executive_params
from zgrasp.services.sim.kinematics import solve_ik
from zgrasp.services.sim.params import load_sim_params

DEPTH_TOL_M = 1e-4
AGREE_SHARE = 0.999
EDGE_JUMP_M = 0.005  # a 4-neighbour this much nearer or farther: the pixel is on a depth edge


def make_world(renderer: str, **overrides):
    from zgrasp.services.sim.world import SimWorld

    return SimWorld(load_sim_params(overrides={"depth_renderer": renderer, **overrides}))


@pytest.fixture(scope="module")
def worlds():
    """``{renderer: world}`` with the sensor noise off."""
    return {r: make_world(r, depth_noise=False) for r in ("sapien", "raycast")}


def survey_view(world=None) -> np.ndarray:
    """The executive's first view (``config/executive.toml``)."""
    return load_executive_params().survey_view()


def above(world, height_m: float = 0.45) -> np.ndarray:
    """The sensor straight above the object, looking down."""
    x, y = world.object_pose()[:2, 3]
    return look_at(np.array([x, y, height_m]), np.array([x, y, 0.0]), np.array([1.0, 0.0, 0.0]))


def place(world, name: str, seed: int, view, gripper_width_m: float) -> None:
    """The object at its seeded pose, the sensor at ``view(world)``, the fingers at ``gripper_width_m``."""
    world.reset(name, seed=seed)
    place_sensor(world, view(world), gripper_width_m)


def place_sensor(world, T: np.ndarray, gripper_width_m: float) -> None:
    q = solve_ik(world.robot_model, T, world.arm_qpos(), world.robot_model.T_flange_sensor)
    assert q is not None, "no IK solution for the view"
    world.set_arm_qpos(q, gripper_width_m=gripper_width_m)
    np.testing.assert_allclose(world.sensor_pose(), T, atol=1e-4)


def on_depth_edge(z: np.ndarray) -> np.ndarray:
    """Pixels with a 4-neighbour more than EDGE_JUMP_M away in depth, or next to no depth at all."""
    zz = np.where(np.isfinite(z), z, np.inf)
    edge = np.zeros(z.shape, bool)
    for axis in (0, 1):
        with np.errstate(invalid="ignore"):  # inf - inf: no depth on both sides, an edge all the same
            jump = ~(np.abs(np.diff(zz, axis=axis)) <= EDGE_JUMP_M)
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        edge[tuple(lo)] |= jump
        edge[tuple(hi)] |= jump
    return edge


SCENES = [
    ("box", 3, survey_view, 0.085),
    ("water_bottle", 7, survey_view, 0.085),
    ("beer_bottle", 11, above, 0.04),
]


@pytest.mark.parametrize("name,seed,view,width", SCENES, ids=[s[0] for s in SCENES])
def test_noise_free_depth_agrees(worlds, name, seed, view, width):
    for w in worlds.values():
        place(w, name, seed, view, width)
    zs, zr = worlds["sapien"].render_depth_true(), worlds["raycast"].render_depth_true()
    both = np.isfinite(zs) & np.isfinite(zr)
    assert both.sum() > 0.9 * zs.size
    near = worlds["sapien"].params.camera_near_m
    assert (zs[both] < near).sum() > 1000, "the fingers should be in the picture, nearer than the sensor range"
    err = np.abs(zs - zr)[both]
    assert np.mean(err <= DEPTH_TOL_M) >= AGREE_SHARE, np.quantile(err, [0.5, 0.99, 0.999])
    off = both & (np.abs(zs - zr) > DEPTH_TOL_M)
    assert np.all(on_depth_edge(zs)[off] | on_depth_edge(zr)[off])
    assert np.all((on_depth_edge(zs) | on_depth_edge(zr))[np.isfinite(zs) ^ np.isfinite(zr)])


@pytest.mark.parametrize("name,seed,view,width", SCENES[:2], ids=[s[0] for s in SCENES[:2]])
def test_sensor_frames_agree_noise_off(worlds, name, seed, view, width):
    """The DepthFrame path: same intrinsics and size, the range filter, valid masks equal up to edge pixels."""
    for w in worlds.values():
        place(w, name, seed, view, width)
    fs, fr = worlds["sapien"].capture(), worlds["raycast"].capture()
    assert fs.depth.shape == fr.depth.shape and fs.depth.dtype == fr.depth.dtype
    assert (fs.fx, fs.fy, fs.cx, fs.cy) == (fr.fx, fr.fy, fr.cx, fr.cy)
    vs, vr = np.isfinite(fs.depth), np.isfinite(fr.depth)
    assert vs.sum() > 0.5 * vs.size
    edge = on_depth_edge(fs.depth) | on_depth_edge(fr.depth)
    assert np.all(edge[vs ^ vr])
    both = vs & vr
    assert np.mean(np.abs(fs.depth - fr.depth)[both] <= DEPTH_TOL_M) >= AGREE_SHARE


def test_noisy_frames_draw_the_same_noise():
    """Noise on: the same scene seed and frame number give the same noise from both renderers."""
    noisy = {r: make_world(r) for r in ("sapien", "raycast")}
    for w in noisy.values():
        place(w, "water_bottle", 5, survey_view, 0.085)
    fs, fr = noisy["sapien"].capture(), noisy["raycast"].capture()
    p = noisy["sapien"].params
    both = np.isfinite(fs.depth) & np.isfinite(fr.depth)
    z = fs.depth[both].astype(np.float64)
    disparity_step_m = z ** 2 * p.depth_disparity_step_px / (fs.fx * p.depth_baseline_m)
    close = np.abs(fs.depth[both] - fr.depth[both]) <= disparity_step_m * 1.01 + DEPTH_TOL_M
    assert both.sum() > 0.5 * fs.depth.size
    assert np.mean(close) >= AGREE_SHARE
    assert np.mean(np.isfinite(fs.depth) ^ np.isfinite(fr.depth)) < 0.001


def test_removed_object_is_not_drawn(worlds):
    """A reset swaps the object: the ray caster draws the new one only (no stale cached mesh)."""
    for w in worlds.values():
        place(w, "beer_bottle", 2, above, 0.085)
    view = worlds["raycast"].sensor_pose()
    first = worlds["raycast"].render_depth_true()
    far_away = np.eye(4)
    far_away[:3, 3] = (0.45, -0.3, 0.0)
    for w in worlds.values():
        w.reset("box", pose=far_away)
        place_sensor(w, view, 0.085)
    zs, zr = worlds["sapien"].render_depth_true(), worlds["raycast"].render_depth_true()
    assert np.mean(np.abs(first - zr) > 0.05) > 0.01, "the bottle's pixels should now see the table"
    both = np.isfinite(zs) & np.isfinite(zr)
    assert np.mean(np.abs(zs - zr)[both] <= DEPTH_TOL_M) >= AGREE_SHARE
