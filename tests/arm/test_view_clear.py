"""A move of the wrist camera keeps the arm out of the camera's view (issue 8, physics from random views).

Sent to look from a low pose beside the arm's base, the IK solution nearest the home posture that
is collision-free had the shoulder turned half a turn, with the forearm across the middle of the
image: the camera saw its own arm and, on the second view, none of the object (the paper's oatmeal
box at the bench's tuning seed 3). The planner now tries the solutions whose arm links stay out
of a cone about the optical axis first. Checked in SAPIEN's own render of the arm at those joints.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.arm.collision import CollisionModel
from zgrasp.services.arm.ik import ArmKinematics
from zgrasp.services.arm.trajectory import MotionPlanner
from zgrasp.services.sim.world import SimWorld

# the sensor pose of that episode's random survey view (world, m), its rotation's columns the optical axes
LOW_VIEW_ROTATION = np.array([[0.323, -0.557, 0.765], [-0.946, -0.19, 0.261], [0.0, -0.808, -0.589]])
LOW_VIEW_EYE_M = (-0.0055, -0.1725, 0.3889)
NEAR_M = 0.35   # the sensor's minimum range: the arm in the image returns nothing past it


def low_view() -> np.ndarray:
    u, _, vt = np.linalg.svd(LOW_VIEW_ROTATION)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = u @ vt, LOW_VIEW_EYE_M
    return T


@pytest.fixture(scope="module")
def planner(model, params):
    kinematics = ArmKinematics(model, params)
    return MotionPlanner(kinematics, CollisionModel(model, load_gripper_spec(), params, kinematics), params)


@pytest.fixture(scope="module")
def world():
    w = SimWorld()
    w.reset("oatmeal_box", seed=0)
    return w


def share_of_the_image_centre_nearer_than_range(world: SimWorld, q: np.ndarray) -> float:
    world.set_arm_qpos(np.asarray(q, float))
    depth = world.render_depth_true()
    h, w = depth.shape
    centre = depth[h // 4:3 * h // 4, w // 4:3 * w // 4]
    return float(np.mean(np.isfinite(centre) & (centre < NEAR_M)))


def test_the_camera_is_sent_to_look_with_the_arm_out_of_its_view(model, planner, world):
    home, T = np.asarray(model.home_joints_rad, float), low_view()
    plan = planner.plan(home, T, model.T_flange_sensor)
    assert plan.ok, plan.reason
    assert not planner.collision.view_blocked(plan.goal, T)[0]
    assert share_of_the_image_centre_nearer_than_range(world, plan.goal) == 0.0
    assert np.allclose(world.sensor_pose(), T, atol=1e-3)

    # the nearest collision-free solution, as the planner took it before: the forearm across the image
    solutions = planner.kin.solve(T, seed=home, T_flange_frame=model.T_flange_sensor).solutions
    nearest = planner._plan_free(home, solutions, model.T_flange_sensor, dict(relax_from=home))
    assert nearest.ok and planner.collision.view_blocked(nearest.goal, T)[0]
    assert share_of_the_image_centre_nearer_than_range(world, nearest.goal) > 0.5


def test_a_move_of_the_hand_keeps_the_nearest_solution(model, planner):
    """Only the camera's moves are reordered: a TCP move goes on taking the nearest solution."""
    home, T = np.asarray(model.home_joints_rad, float), low_view()
    T_tcp = T @ np.linalg.inv(model.T_flange_sensor) @ model.T_flange_tcp   # the TCP where the camera was
    solutions = planner.kin.solve(T_tcp, seed=home).solutions
    plain = planner._plan_free(home, solutions, model.T_flange_tcp, dict(relax_from=home))
    plan = planner.plan(home, T_tcp)
    assert plan.ok and np.allclose(plan.goal, plain.goal)
