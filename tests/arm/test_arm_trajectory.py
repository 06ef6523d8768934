"""Planning and timing: limits honoured by the sampled trajectory, exact end, straight lines, via paths."""

import numpy as np
import pytest

from tests.arm.poses import tcp_down
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.arm.collision import CollisionModel, densify
from zgrasp.services.arm.ik import ArmKinematics, pose_error
from zgrasp.services.arm.trajectory import MotionPlanner, finite_differences, joint_limits, time_parameterize


@pytest.fixture(scope="module")
def planner(model, params):
    kin = ArmKinematics(model, params)
    return MotionPlanner(kin, CollisionModel(model, load_gripper_spec(), params, kin), params)


def assert_within_limits(traj, vmax, amax, dt):
    times, Q = traj.times, traj.positions
    np.testing.assert_allclose(np.diff(times), dt, atol=1e-12)
    vel, acc = finite_differences(times, Q)
    # independent finite differences, from rest and back to rest
    v2 = np.diff(Q, axis=0) / dt
    a2 = np.diff(np.vstack([np.zeros(6), v2, np.zeros(6)]), axis=0) / dt
    np.testing.assert_allclose(vel, v2, atol=1e-8)
    np.testing.assert_allclose(acc, a2, atol=1e-6)
    assert np.all(np.abs(v2) <= vmax + 1e-9), np.max(np.abs(v2) / vmax)
    assert np.all(np.abs(a2) <= amax + 1e-9), np.max(np.abs(a2) / amax)


@pytest.mark.parametrize("speed_scale", [1.0, 0.3])
def test_free_move_respects_limits_and_ends_exactly_at_the_target(model, params, planner, speed_scale):
    q0 = np.array(model.home_joints_rad)
    T = tcp_down(0.6, -0.2, 0.05, yaw=0.7)
    plan = planner.plan(q0, T, motion="free")
    assert plan.ok, plan.reason
    vmax, amax = joint_limits(model, params, speed_scale)
    traj = time_parameterize(plan.waypoints, vmax, amax, params.trajectory_dt_s)
    assert_within_limits(traj, vmax, amax, params.trajectory_dt_s)
    np.testing.assert_array_equal(traj.positions[0], q0)
    np.testing.assert_array_equal(traj.positions[-1], plan.waypoints[-1])
    dp, da = pose_error(model.tcp_pose(traj.positions[-1]), T)
    assert dp < 1e-6 and da < 1e-6
    # near time-optimal: some joint gets close to its velocity or acceleration limit
    vel, acc = finite_differences(traj.times, traj.positions)
    assert max(np.max(np.abs(vel) / vmax), np.max(np.abs(acc) / amax)) > 0.8


def test_timing_of_a_dense_curved_path(model, params):
    s = np.linspace(0, 1, 400)[:, None]
    W = np.hstack([np.sin(3 * s), np.cos(2 * s), s, -s, 0.5 * np.sin(5 * s), np.zeros_like(s)])
    vmax, amax = joint_limits(model, params)
    traj = time_parameterize(W, vmax, amax, params.trajectory_dt_s)
    assert_within_limits(traj, vmax, amax, params.trajectory_dt_s)
    np.testing.assert_array_equal(traj.positions[-1], W[-1])


def test_no_motion_gives_a_valid_trajectory(model, params):
    q = np.array(model.home_joints_rad)
    traj = time_parameterize(np.array([q, q]), *joint_limits(model, params), params.trajectory_dt_s)
    assert len(traj.times) >= 2
    np.testing.assert_array_equal(traj.positions[-1], q)


def test_linear_move_keeps_the_tcp_on_the_line(model, params, planner):
    q0 = planner.kin.solve(tcp_down(0.45, 0.15, 0.25), seed=np.array(model.home_joints_rad)).q
    T_goal = tcp_down(0.62, -0.12, 0.06, yaw=0.5)
    plan = planner.plan(q0, T_goal, motion="linear")
    assert plan.ok, plan.reason
    vmax, amax = joint_limits(model, params)
    traj = time_parameterize(plan.waypoints, vmax, amax, params.trajectory_dt_s)
    assert_within_limits(traj, vmax, amax, params.trajectory_dt_s)
    a, b = model.tcp_pose(q0)[:3, 3], T_goal[:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    # every sample of the trajectory, and points between samples
    Q = densify(traj.positions, 0.005)
    P = np.array([model.tcp_pose(q)[:3, 3] for q in Q])
    off = P - a
    along = off @ u
    dev = np.linalg.norm(off - np.outer(along, u), axis=1)
    assert dev.max() < 1e-3, dev.max()
    assert along.min() > -1e-3 and along.max() < np.linalg.norm(b - a) + 1e-3
    assert np.all(np.diff(along[:: max(1, len(along) // 50)]) > -1e-4)  # moving forward along the line
    dp, da = pose_error(model.tcp_pose(traj.positions[-1]), T_goal)
    assert dp < 1e-4 and da < 1e-4


def test_linear_move_into_the_table_is_refused(model, planner):
    q0 = planner.kin.solve(tcp_down(0.5, 0.0, 0.2), seed=np.array(model.home_joints_rad)).q
    plan = planner.plan(q0, tcp_down(0.5, 0.0, 0.005), motion="linear")
    assert plan.code == "collision"


def test_blocked_straight_path_goes_via_a_lift(model, params, planner):
    q0 = np.array([-0.125, -1.1625, 1.6726, -0.8507, -0.6056, -2.8002])
    q1 = np.array([-0.2703, -1.6951, 2.4517, -2.8236, -1.5837, -2.6546])
    cm = planner.collision
    assert not cm.check(q0).any and not cm.check(q1).any
    assert cm.check_path(np.array([q0, q1])).any  # the straight joint path is blocked
    T1 = model.tcp_pose(q1)
    plan = planner.plan(q0, T1, motion="free")
    assert plan.ok, plan.reason
    assert len(plan.waypoints) > 2
    assert not cm.check_path(plan.waypoints, step_rad=0.005).any  # independently, finer
    dp, da = pose_error(model.tcp_pose(plan.waypoints[-1]), T1)
    assert dp < 1e-4 and da < 1e-4
    vmax, amax = joint_limits(model, params)
    assert_within_limits(time_parameterize(plan.waypoints, vmax, amax, params.trajectory_dt_s), vmax, amax,
                         params.trajectory_dt_s)


def test_goal_below_the_table_is_a_collision(model, planner):
    plan = planner.plan(np.array(model.home_joints_rad), tcp_down(0.5, 0.0, -0.05))
    assert plan.code == "collision"


def test_linear_move_through_the_shoulder_singularity_is_refused(model, planner):
    # straight over the base axis: the wrist centre passes inside the shoulder offset cylinder
    q0 = planner.kin.solve(tcp_down(0.4, 0.0, 0.4), seed=np.array(model.home_joints_rad)).q
    plan = planner.plan(q0, tcp_down(-0.4, 0.0, 0.4), motion="linear")
    assert plan.code == "ik_failure", plan
    assert plan.reason
