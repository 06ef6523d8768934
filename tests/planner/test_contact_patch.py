"""The pads' contact patch on the modelled object (``antipodal.pad_patch_tan``, ``patch_friction``)
against surfaces whose normals are known: a cylinder's wall, a ball touched off its equator, a
box's rim, walls tilted across and along the approach, and nothing at all; then first views of
the procedural train split (tuning data) whose first grasp needed more friction than its estimate
said, until the patch term saw the surface slope under the pads."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.grasp_check import TrueObject
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.services.planner.antipodal import pad_patch_tan, patch_friction

from .test_closing_support import rod, top_grasp

OPENING_M = 0.085


def ball(radius: float, centre, step: float = 0.0015) -> np.ndarray:
    """Points evenly spread over a sphere (Fibonacci lattice, about ``step`` apart, m)."""
    n = int(4 * np.pi * radius ** 2 / step ** 2)
    i = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1 - 2 * i / n), np.pi * (1 + 5 ** 0.5) * i
    unit = np.column_stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)])
    return np.asarray(centre, float) + radius * unit


def test_a_cylinders_wall_needs_no_friction(params):
    wall = rod(0.03, 0.12)
    T = top_grasp((0.0, 0.0, 0.06))                      # closing along y through the axis, pads vertical
    assert patch_friction(wall, T, OPENING_M, params) < 0.1


def test_a_centred_ball_needs_little(params):
    assert patch_friction(ball(0.04, (0.0, 0.0, 0.0)), np.eye(4), OPENING_M, params) < 0.15


@pytest.mark.parametrize("centre_z_m", [0.035, 0.045])
def test_a_ball_beyond_the_pad_tips_slopes_by_its_latitude(params, centre_z_m):
    """The pads end at z = pad_length / 2, short of the ball's equator: they first touch it at their
    tips, where its normal leaves the closing axis by asin((centre_z - pad_length / 2) / r). The
    patch reaches down the ball from there (``contact_patch_depth_m`` of closing), where it slopes
    more, so the plane fitted to it leans a little more than the tips' normal."""
    radius = 0.04
    lean = np.arcsin((centre_z_m - 0.5 * params.gripper.pad_length_m) / radius)
    points = ball(radius, (0.0, 0.0, centre_z_m))
    for side in (-1.0, 1.0):
        measured = np.arctan(pad_patch_tan(points, side, OPENING_M, params))
        assert lean - np.radians(1.0) <= measured <= lean + np.radians(8.0)


def grid(xs, ys, zs) -> np.ndarray:
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)


def test_a_boxs_top_behind_its_rim_is_not_under_the_pad(params):
    """A box 60 mm thick whose top face is 10 mm into the pads' length (TCP z is the approach): the
    pads see its walls, the top face lies behind the rim, and the walls need no friction."""
    step, half = 0.0015, 0.03
    span = np.arange(-0.03, 0.03, step)
    depth = np.arange(0.01, 0.10, step)
    walls = np.concatenate([grid(span, [-half, half], depth),
                            grid(span, np.arange(-half, half, step), [0.01])])   # the top face
    for side in (-1.0, 1.0):
        assert pad_patch_tan(walls, side, OPENING_M, params) < 0.05


@pytest.mark.parametrize("tilt_deg", [10.0, 20.0, 30.0])
def test_a_flat_wall_needs_tan_of_its_tilt_across_or_along_the_pad(params, tilt_deg):
    """A flat wall turned about the approach (its tilt across the pad's width) or leaning along it
    (a slope along the pad's length, which no estimate on the approach's XOY sees)."""
    step, tan = 0.0015, np.tan(np.radians(tilt_deg))
    x, z = (c.ravel() for c in np.meshgrid(np.arange(-0.03, 0.03, step), np.arange(-0.03, 0.03, step)))
    turned = np.column_stack([x, 0.025 + tan * x, z])
    leaning = np.column_stack([x, 0.025 + tan * z, z])
    for wall in (turned, leaning):
        assert pad_patch_tan(wall, 1.0, OPENING_M, params) == pytest.approx(tan, rel=1e-6)


def test_nothing_under_a_pad_gives_no_estimate(params):
    far = ball(0.01, (0.2, 0.0, 0.0))
    assert np.isnan(pad_patch_tan(far, 1.0, OPENING_M, params))
    assert patch_friction(far, np.eye(4), OPENING_M, params) == 0.0


def test_the_estimate_does_not_depend_on_where_the_hand_is(params):
    points = ball(0.04, (0.0, 0.0, 0.035))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.4, -1.1, 2.0]).as_matrix()
    T[:3, 3] = [0.3, -0.2, 0.8]
    moved = points @ T[:3, :3].T + T[:3, 3]
    assert patch_friction(moved, T, OPENING_M, params) == pytest.approx(
        patch_friction(points, np.eye(4), OPENING_M, params), abs=1e-6)


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


# the survey view of these train objects: without the patch term the first grasp needs more
# friction than the judge's mu allows; with it the first grasp is sound
SLOPING = ("proc-train-0031", "proc-train-0619", "proc-train-0749")


@pytest.mark.parametrize("name", SLOPING)
def test_the_patch_term_turns_a_slipping_first_grasp_sound(evaluator, name):
    seed = episode_seed(0, name, 0)
    spec, T_object, world = evaluator.place(name, seed)
    points, T = evaluator.cloud([*evaluator.table_meshes(), world], evaluator.survey_pose(), seed, 0)
    truth = TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)
    plan = evaluator.planners["multi_approach"]
    without = plan(points, T, evaluator.planner_params.model_copy(update={"friction_patch_weight": 0.0}), 0, 0)
    assert without.kind == "grasp"
    before = _judge(evaluator, without.ranked_grasps[0], truth)
    assert not before.sound and before.mu_needed > evaluator.params.mu_max, before.detail
    with_patch = plan(points, T, evaluator.planner_params, 0, 0)
    assert with_patch.kind == "grasp"
    after = _judge(evaluator, with_patch.ranked_grasps[0], truth)
    assert after.sound, after.detail
