"""One table clearance for planner and arm: the planner keeps the fingers, as the arm models them,
the gripper spec's ``finger_table_clearance_m`` above the table, and the arm refuses below it."""

from __future__ import annotations

import numpy as np

from zgrasp.common.config import CONFIG_DIR, load_params
from zgrasp.common.geometry import make_transform
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.robot_model import load_robot_model
from zgrasp.services.arm.collision import CollisionModel
from zgrasp.services.arm.params import ArmParams
from zgrasp.services.planner.collision import hand_collisions
from zgrasp.services.planner.params import load_planner_params
from zgrasp.services.planner.plane import Plane


def arm_fingers(spec):
    """The arm's own finger capsules (TCP frame): (a, b, radius) per finger."""
    model = CollisionModel(load_robot_model(), spec, load_params(ArmParams, CONFIG_DIR / "arm.toml"))
    return [(np.array(b.a), np.array(b.b), b.radius) for b in model.bodies if b.name.startswith("finger")]


def test_planner_and_arm_read_one_clearance_number():
    spec = load_gripper_spec()
    arm = load_params(ArmParams, CONFIG_DIR / "arm.toml")
    planner = load_planner_params()
    assert arm.finger_table_margin_m == planner.table_clearance_m == spec.finger_table_clearance_m


def test_the_planner_checks_the_fingers_the_arm_checks():
    spec = load_gripper_spec()
    ours = [(np.array(a), np.array(b)) for a, b in spec.finger_capsules()]
    theirs = arm_fingers(spec)
    assert len(theirs) == 2
    for (a, b, radius), (pa, pb) in zip(sorted(theirs, key=lambda f: -f[0][1]), ours):
        np.testing.assert_allclose(a, pa, atol=1e-12)
        np.testing.assert_allclose(b, pb, atol=1e-12)
        assert radius == spec.finger_capsule_radius_m


def random_rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_no_hand_the_planner_keeps_clear_of_the_table_is_below_the_arms_limit():
    """Random hand poses just above a table at z = 0, many opened narrower than the widest (the arm
    models the fingers at the widest): every one the planner accepts has the arm's fingers at least
    the clearance above the table."""
    spec, params = load_gripper_spec(), load_planner_params()
    fingers = arm_fingers(spec)
    table = Plane(np.array([0.0, 0.0, 1.0]), 0.0, 0)
    rng = np.random.default_rng(8)
    accepted = 0
    for _ in range(400):
        R = random_rotation(rng)
        T = make_transform(R, np.array([0.0, 0.0, rng.uniform(0.0, 0.08)]))
        opening = rng.uniform(0.02, spec.max_opening_m)
        report = hand_collisions(T, np.zeros(1), np.zeros((0, 3)), table, spec, opening, 0.0, 0.0,
                                 params.table_clearance_m)[0]
        if not report.free:
            continue
        accepted += 1
        lowest = min(min((T[:3, :3] @ a + T[:3, 3])[2], (T[:3, :3] @ b + T[:3, 3])[2]) - r for a, b, r in fingers)
        assert lowest >= params.table_clearance_m - 1e-9, (lowest, R.tolist(), opening)
    assert accepted > 50
