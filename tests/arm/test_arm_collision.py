"""The capsule collision model: table half-space, self-collision, obstacle points."""

import numpy as np
import pytest

from tests.arm.poses import tcp_down
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.arm.collision import CollisionModel, segment_distance
from zgrasp.services.arm.ik import ArmKinematics


@pytest.fixture(scope="module")
def cm(model, params):
    return CollisionModel(model, load_gripper_spec(), params)


@pytest.fixture(scope="module")
def kin(model, params):
    return ArmKinematics(model, params)


def test_home_is_free(model, cm):
    rep = cm.check(np.array(model.home_joints_rad))
    assert not rep.any, rep.reason()


def test_tcp_below_the_table_is_flagged(model, cm, kin):
    res = kin.solve(tcp_down(0.5, 0.0, -0.02), seed=np.array(model.home_joints_rad))
    assert res.ok
    assert model.tcp_pose(res.q)[2, 3] < 0
    rep = cm.check(res.q)
    assert rep.any
    assert "table" in rep.reason()


def test_clear_pose_above_the_table_is_free(model, cm, kin):
    q = kin.solve(tcp_down(0.5, 0.1, 0.10), seed=np.array(model.home_joints_rad)).q
    assert not cm.check(q).any


def test_finger_tips_may_go_lower_only_when_contact_is_allowed(model, cm, kin, params):
    g = load_gripper_spec()
    # finger tips 5 mm above the table: inside the 10 mm table margin, outside the 2 mm finger margin
    z = g.pad_length_m / 2 + 0.005
    assert params.finger_table_margin_m < 0.005 < params.table_margin_m
    q = kin.solve(tcp_down(0.5, 0.0, z), seed=np.array(model.home_joints_rad)).q
    rep = cm.check(q)
    assert rep.any and "finger" in rep.reason()
    assert not cm.check(q, allow_contact=True).any
    # but not through the table
    q_low = kin.solve(tcp_down(0.5, 0.0, g.pad_length_m / 2 - 0.005), seed=np.array(model.home_joints_rad)).q
    assert cm.check(q_low, allow_contact=True).any


def test_self_collision_tool_against_forearm(model, cm):
    q = np.array([0.0, -1.5708, 1.5708, 1.2292, -1.5708, 0.0])  # wrist 1 folded: the tool points back at the forearm
    rep = cm.check(q)
    assert rep.any and "hits" in rep.reason()
    assert "table" not in rep.reason()  # a self-collision only
    assert model.tcp_pose(q)[2, 3] > 0.3


def test_obstacle_points(model, cm):
    q = np.array(model.home_joints_rad)
    tcp = model.tcp_pose(q)[:3, 3]
    palm = model.tcp_pose(q)[:3, :3] @ np.array([0, 0, -0.04]) + tcp
    assert cm.check(q, points=np.array([palm])).any
    assert not cm.check(q, points=np.array([tcp + [0.0, 0.0, -0.5]])).any
    assert not cm.check(q, points=np.zeros((0, 3))).any


def test_relaxed_start_allows_leaving_but_not_going_deeper(model, cm, kin):
    g = load_gripper_spec()
    home = np.array(model.home_joints_rad)
    q_grasp = kin.solve(tcp_down(0.5, 0.0, g.pad_length_m / 2 + 0.004), seed=home).q  # contact allowed here
    q_up = kin.solve(tcp_down(0.5, 0.0, 0.2), seed=q_grasp).q
    q_down = kin.solve(tcp_down(0.5, 0.0, g.pad_length_m / 2 + 0.001), seed=q_grasp).q
    assert cm.check(q_grasp).any
    assert not cm.check(np.array([q_grasp, q_up]), relax_from=q_grasp).any
    assert cm.check(q_down, relax_from=q_grasp).any


def test_segment_distance_against_brute_force():
    rng = np.random.default_rng(0)
    P1, Q1, P2, Q2 = (rng.normal(size=(300, 3)) for _ in range(4))
    d = segment_distance(P1, Q1, P2, Q2)
    s = np.linspace(0, 1, 401)
    for i in range(300):
        a = P1[i] + s[:, None] * (Q1[i] - P1[i])
        b = P2[i] + s[:, None] * (Q2[i] - P2[i])
        brute = np.min(np.linalg.norm(a[:, None] - b[None], axis=-1))
        assert d[i] <= brute + 1e-12
        assert brute - d[i] < 5e-3
