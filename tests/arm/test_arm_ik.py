"""Analytic UR5 IK against the robot model's forward kinematics."""

import numpy as np
import pytest

from zgrasp.services.arm.ik import ArmKinematics, pose_error
from zgrasp.services.arm.params import ArmParams

POS_TOL_M = 1e-4
ANG_TOL_RAD = np.radians(0.01)


@pytest.fixture(scope="module")
def kin(model):
    return ArmKinematics(model, ArmParams())


def test_batched_fk_matches_robot_model(model, kin):
    rng = np.random.default_rng(1)
    Q = rng.uniform(-np.pi, np.pi, (20, 6))
    F = kin.link_frames(Q)
    for q, frames in zip(Q, F):
        np.testing.assert_allclose(frames, np.array(model.link_transforms(q)), atol=1e-12)


def test_ik_round_trip_on_random_reachable_poses(model, kin):
    rng = np.random.default_rng(0)
    Q = rng.uniform(-np.pi, np.pi, (250, 6))
    n_checked = 0
    for q in Q:
        T = model.tcp_pose(q)
        seed = rng.uniform(-np.pi, np.pi, 6)
        res = kin.solve(T, seed=seed)
        assert res.ok, res.reason
        assert 1 <= len(res.solutions) <= 8
        for sol in res.solutions:  # every returned solution reaches the pose, within the limits
            dp, da = pose_error(model.tcp_pose(sol), T)
            assert dp < POS_TOL_M and da < ANG_TOL_RAD, (q, sol, dp, da)
            assert kin.within_limits(sol)
        # the true configuration is among them (up to 2 pi per joint)
        wrapped = [np.angle(np.exp(1j * (s - q))) for s in res.solutions]
        assert min(np.max(np.abs(w)) for w in wrapped) < 1e-6
        n_checked += 1
    assert n_checked >= 200


def test_ik_picks_the_solution_nearest_the_seed(model, kin):
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2.5, 2.5, (50, 6)):
        res = kin.solve(model.tcp_pose(q), seed=q + rng.normal(0, 0.01, 6))
        assert res.ok
        np.testing.assert_allclose(res.q, q, atol=1e-6)


def test_ik_for_the_sensor_frame(model, kin):
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.6, 0.4])
    res = kin.solve(model.sensor_pose(q), seed=q, T_flange_frame=model.T_flange_sensor)
    assert res.ok
    dp, da = pose_error(model.sensor_pose(res.q), model.sensor_pose(q))
    assert dp < POS_TOL_M and da < ANG_TOL_RAD


def test_ik_at_the_wrist_singularity(model, kin):
    q = np.array([0.3, -1.2, 1.4, -0.5, 0.0, 0.7])  # q5 = 0: wrist 1 and wrist 3 axes aligned
    T = model.tcp_pose(q)
    res = kin.solve(T, seed=q)
    assert res.ok, res.reason
    dp, da = pose_error(model.tcp_pose(res.q), T)
    assert dp < POS_TOL_M and da < ANG_TOL_RAD
    np.testing.assert_allclose(res.q, q, atol=1e-6)  # q6 kept at the seed's value


def test_unreachable_pose_has_no_solution(model, kin):
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.3]
    res = kin.solve(T)
    assert res.code == "unreachable"
    assert res.q is None and res.solutions == []
    assert kin.analytic(T @ np.linalg.inv(model.T_flange_tcp)) == []
