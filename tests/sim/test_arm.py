"""The arm: URDF kinematics equal RobotModel's, IK targets are reached, bad trajectories refused."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.services.sim.kinematics import solve_ik, top_down_tcp


def test_sim_fk_equals_robot_model(home):
    world, rm = home, home.robot_model
    rng = np.random.default_rng(1)
    for _ in range(25):
        world.set_arm_qpos(rng.uniform(-3.0, 3.0, 6))
        q = world.arm_qpos()  # what the sim holds (float32), evaluated by the model in float64
        for sim_T, model_T in ((world.flange_pose(), rm.flange_pose(q)), (world.tcp_pose(), rm.tcp_pose(q)),
                               (world.sensor_pose(), rm.sensor_pose(q))):
            assert np.linalg.norm(sim_T[:3, 3] - model_T[:3, 3]) < 1e-6
            assert np.abs(sim_T[:3, :3] - model_T[:3, :3]).max() < 2e-6


def test_home_holds_still_under_gravity(home):
    q0 = home.arm_qpos()
    home.hold(1.0)
    assert np.abs(home.arm_qpos() - q0).max() < 1e-4


@pytest.mark.parametrize("target", [(0.45, -0.10, 0.25, 0.3), (0.60, 0.12, 0.15, -1.0), (0.40, 0.0, 0.35, 2.0)])
def test_reaches_ik_target(home, target):
    world, rm = home, home.robot_model
    x, y, z, yaw = target
    T_goal = top_down_tcp(np.array([x, y, z]), yaw)
    T_goal[:3, :3] = T_goal[:3, :3] @ Rotation.from_euler("x", 0.2).as_matrix()  # not only straight down
    q = solve_ik(rm, T_goal, world.arm_qpos())
    assert q is not None
    seen = []
    world.observer = lambda w: seen.append(w.joint_state())
    try:
        r = world.move_joints(q)
    finally:
        world.observer = None
    assert r.ok, r.reason
    T = world.tcp_pose()
    assert np.linalg.norm(T[:3, 3] - T_goal[:3, 3]) < 1e-3
    angle = np.linalg.norm(Rotation.from_matrix(T[:3, :3].T @ T_goal[:3, :3]).as_rotvec())
    assert np.rad2deg(angle) < 0.5
    # the states published during the move are the sim's own, in order of sim time
    assert len(seen) >= 5
    stamps = [s.stamp for s in seen]
    assert stamps == sorted(stamps) and stamps[-1] <= world.sim_time_s
    last = world.joint_state()
    np.testing.assert_allclose(last.positions, world.arm_qpos())
    assert last.names == list(rm.joint_names)


def test_execute_reports_tracking_and_duration(home):
    q0 = home.arm_qpos()
    times = np.array([0.0, 0.5, 1.0])
    pos = np.vstack([q0, q0 + 0.1, q0 + 0.2])
    t0 = home.sim_time_s
    r = home.execute(times, pos)
    assert r.ok and r.duration_s >= 1.0 and home.sim_time_s - t0 == pytest.approx(r.duration_s)
    assert r.max_tracking_error_rad < 0.05
    np.testing.assert_allclose(r.final_positions, q0 + 0.2, atol=1e-3)


def _bad(world, times, pos, match):
    from zgrasp.services.sim.world import BadTrajectory

    with pytest.raises(BadTrajectory, match=match):
        world.execute(np.asarray(times, float), np.asarray(pos, float))


def test_bad_trajectories_are_refused(home):
    q0 = home.arm_qpos()
    _bad(home, [0.0, 1.0], np.zeros((2, 5)), "positions must be")
    _bad(home, [0.0, 1.0, 0.5], np.vstack([q0, q0, q0]), "increase strictly")
    _bad(home, [0.0, 1.0], np.vstack([q0, q0 * np.nan]), "NaN")
    _bad(home, [0.0, 1.0], np.vstack([q0, q0 + [0, 0, 4.0, 0, 0, 0]]), "outside its limits")
    _bad(home, [0.0, 0.1], np.vstack([q0, q0 + [1.0, 0, 0, 0, 0, 0]]), "rad/s")
    _bad(home, [0.0, 1.0], np.vstack([q0 + 0.5, q0]), "arm is at")
    _bad(home, [0.0, 1.0, 2.0], np.vstack([q0, q0]), "times but")
    # nothing moved
    np.testing.assert_allclose(home.arm_qpos(), q0, atol=1e-6)


def test_blocked_motion_is_a_protective_stop(home):
    """Driving the TCP into the table stops the arm instead of tunnelling through."""
    world, rm = home, home.robot_model
    T = top_down_tcp(np.array([0.5, 0.0, -0.05]), np.pi)
    q = solve_ik(rm, T, world.arm_qpos())
    assert q is not None
    r = world.move_joints(q, duration_s=2.0)
    assert not r.ok
    assert world.tcp_pose()[2, 3] > 0.0  # the fingers rest on the table, not below it
