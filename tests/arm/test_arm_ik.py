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


def _wrap_one_joint(kin, q, seed, j):
    """The wrapping rule, joint by joint: of q + k turns for k around (seed - q) / 2 pi, the one in
    the limits nearest the seed (the first of equals), clipped; None when none is inside."""
    k = np.round((seed[j] - q[j]) / (2 * np.pi))
    best = None
    for kk in (k - 1, k, k + 1):
        v = q[j] + kk * 2 * np.pi
        if kin.lower[j] - 1e-9 <= v <= kin.upper[j] + 1e-9 and (best is None or abs(v - seed[j]) < abs(best - seed[j])):
            best = v
    return None if best is None else float(np.clip(best, kin.lower[j], kin.upper[j]))


def test_batched_wrapping_is_the_joint_by_joint_rule(kin):
    rng = np.random.default_rng(4)
    Q = rng.uniform(-9.0, 9.0, (400, 6))
    seeds = rng.uniform(-7.0, 7.0, (400, 6))
    for q, seed in zip(Q, seeds):
        wrapped, ok = kin.wrap_rows_to_limits(q[None], seed)
        expected = [_wrap_one_joint(kin, q, seed, j) for j in range(6)]
        assert ok[0] == all(v is not None for v in expected)
        if ok[0]:
            assert wrapped[0].tolist() == expected


def test_solutions_are_those_refined_one_by_one(model, kin):
    """The batched first pass gives bit for bit what wrapping and refining each analytic solution alone gives."""
    rng = np.random.default_rng(5)
    for i in range(150):
        q = rng.uniform(-np.pi, np.pi, 6)
        T = kin.flange_pose(q)
        T[:3, 3] += rng.normal(0.0, 0.002, 3) if i % 4 == 0 else 0.0  # some poses need refining
        seed = q + rng.normal(0.0, 0.3, 6)
        res = kin.solve_flange(T, seed)
        expected = []
        for raw in kin.analytic(T, q6_free=float(seed[5])):
            qw = kin.wrap_to_limits(raw, seed)
            qr = None if qw is None else kin.refine(qw, T)
            if qr is not None and not kin.within_limits(qr):
                qr = kin.wrap_to_limits(qr, seed)
            if qr is None:
                continue
            ep, ea = pose_error(kin.flange_pose(qr), T)
            if ep <= kin.params.ik_position_tolerance_m and ea <= kin.params.ik_angle_tolerance_rad:
                expected.append(qr)
        expected.sort(key=lambda s: kin.distance(s, seed))
        if not expected:
            assert not res.ok
            continue
        assert res.ok and np.array_equal(res.q, expected[0])
