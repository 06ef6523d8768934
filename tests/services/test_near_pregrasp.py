"""A pre-grasp inside the arm's inner workspace, on the real stack: the executive comes in closer.

A grasp taken level from the robot's side of an object puts its pre-grasp, 10 cm back along the
approach, toward the arm's base, where a UR-class arm has no IK solution (its inner workspace) even
though the grasp itself is reachable: the paper bench lost first views of the water bottle to
that. When the arm answers ``unreachable`` there, the executive asks for the pre-grasp
``pregrasp_near_offset_m`` (5 cm) back instead and approaches from it. The pose below is one the
arm's own analytic IK reaches at the grasp and 5 cm back but not 10 cm back.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.geometry import invert_transform, make_transform
from zgrasp.common.robot_model import load_robot_model
from zgrasp.services.arm.ik import ArmKinematics

LEVEL_TOWARD_PLUS_X = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])   # TCP x, y, z in the world
GRASP_XYZ_M = np.array([0.42, 0.0, 0.2])     # in free air, above the fixture's box (0.12 m tall, at x = 0.5)


def ik_solutions(T_world_tcp: np.ndarray) -> int:
    model = load_robot_model()
    kinematics = ArmKinematics(model)
    return len(kinematics.analytic(T_world_tcp @ invert_transform(model.T_flange_tcp)))


def back_along_approach(T: np.ndarray, offset_m: float) -> np.ndarray:
    return T @ make_transform(np.eye(3), np.array([0.0, 0.0, -offset_m]))


def test_the_pose_has_its_pregrasp_inside_the_inner_workspace_and_the_near_one_outside(box_episode):
    ep = box_episode[0]
    T = make_transform(LEVEL_TOWARD_PLUS_X, GRASP_XYZ_M)
    p = ep.ctx.params
    assert ik_solutions(T) > 0 and ik_solutions(back_along_approach(T, p.pregrasp_near_offset_m)) > 0
    assert ik_solutions(back_along_approach(T, p.pregrasp_offset_m)) == 0


def test_an_unreachable_pregrasp_is_retried_closer_and_the_grasp_reached(box_episode):
    ep = box_episode[0]
    refusals: list[str] = []
    reached = ep._reach_grasp(make_transform(LEVEL_TOWARD_PLUS_X, GRASP_XYZ_M), refusals)
    assert reached is not None, refusals
    assert np.linalg.norm(reached[:3, 3] - GRASP_XYZ_M) < 1e-9
    assert refusals and refusals[0].startswith("pregrasp unreachable"), refusals


def test_without_the_near_pregrasp_the_grasp_is_refused(box_episode):
    ep = box_episode[0]
    ep.ctx.params = ep.ctx.params.model_copy(update={"pregrasp_near_offset_m": 0.0})
    refusals: list[str] = []
    assert ep._reach_grasp(make_transform(LEVEL_TOWARD_PLUS_X, GRASP_XYZ_M), refusals) is None
    assert [r.split(":")[0] for r in refusals] == ["pregrasp unreachable"] * 2, refusals
