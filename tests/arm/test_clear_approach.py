"""A pre-grasp is reached in the joints from which the straight approach is clear (issue 8, physics
from random views).

The paper's oatmeal box (28 cm tall) grasped from straight above, near its top, from the joints of a
second view beside it: of the pre-grasp's IK solutions the one nearest those joints has the
shoulder lifted over backwards, and on the straight approach the upper arm comes down onto the
box's side. In SAPIEN the arm stops 35 mm above the grasp with the upper arm on the box (three of
the box's four "collision on approach" failures at bench seed 0 were this, not the planned hand).
The free move to the pre-grasp now names the grasp it goes on to (``then_linear_to``) and the arm
takes the nearest solution from which that line keeps its links clear of the obstacles.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.arm.test_scene_obstacles import virtual_arm_service
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.messages import MoveRequest
from zgrasp.common.messages.codec import decode, encode
from zgrasp.services.arm.collision import CollisionModel
from zgrasp.services.arm.ik import ArmKinematics
from zgrasp.services.arm.trajectory import MotionPlanner, joint_limits, time_parameterize
from zgrasp.services.sim.world import SimWorld

BOX_YAW_RAD = 1.3610                        # the episode's box: yaw about the table normal, centre (m)
BOX_CENTRE_XY_M = (0.5290, 0.0507)
BOX_SIZE_M = (0.19, 0.066, 0.28)            # the library's oatmeal box
SECOND_VIEW_JOINTS_RAD = (-1.762, -1.502, 1.372, -0.411, -1.154, -2.904)   # where the arm stood to look
GRASP_TCP_M = (0.5288, 0.0410, 0.2620)      # straight down, closing across the box's 66 mm
GRASP_CLOSING = (-0.9316, 0.3636, 0.0)
PREGRASP_BACK_M = 0.10
OPENING_M = 0.085


def box_pose() -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(BOX_YAW_RAD), np.sin(BOX_YAW_RAD)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = BOX_CENTRE_XY_M
    return T


def grasp_pose() -> np.ndarray:
    y = np.asarray(GRASP_CLOSING, float)
    z = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = GRASP_TCP_M
    return T


def seen_side_points() -> np.ndarray:
    """Points on the box's top and on its faces turned toward the robot's base (what a view from
    beside the arm shows), 5 mm apart, world frame (m): the plan's obstacles."""
    box = trimesh.creation.box(BOX_SIZE_M)
    box.apply_translation((0.0, 0.0, 0.5 * BOX_SIZE_M[2]))
    box.apply_transform(box_pose())
    points, faces = trimesh.sample.sample_surface_even(box, 1500, radius=0.005, seed=0)
    normals = box.face_normals[faces]
    toward_base = -points[:, :2] / np.linalg.norm(points[:, :2], axis=1, keepdims=True)
    seen = (normals[:, 2] > 0.5) | (np.sum(normals[:, :2] * toward_base, axis=1) > 0.2)
    return points[seen]


@pytest.fixture(scope="module")
def planner(model, params):
    kinematics = ArmKinematics(model, params)
    return MotionPlanner(kinematics, CollisionModel(model, load_gripper_spec(), params, kinematics), params)


def pregrasp_pose() -> np.ndarray:
    T = grasp_pose()
    T[:3, 3] -= PREGRASP_BACK_M * T[:3, 2]
    return T


@pytest.fixture(scope="module")
def pregrasp_goals(planner):
    """The pre-grasp's goal joints: (taken with the grasp named, taken without)."""
    q0, T_pre, points = np.asarray(SECOND_VIEW_JOINTS_RAD), pregrasp_pose(), seen_side_points()
    named = planner.plan(q0, T_pre, points=points, then_linear_to=grasp_pose())
    plain = planner.plan(q0, T_pre, points=points)
    assert named.ok and plain.ok, (named.reason, plain.reason)
    return named.goal, plain.goal


def approach(planner, q: np.ndarray, points: np.ndarray | None):
    return planner.plan(q, grasp_pose(), motion="linear", allow_contact=True, points=points)


def test_the_pregrasp_is_taken_where_the_straight_approach_is_clear(planner, pregrasp_goals):
    named, plain = pregrasp_goals
    points = seen_side_points()
    assert approach(planner, named, points).ok
    hit = approach(planner, plain, points)
    assert hit.code == "collision" and "upper_arm" in hit.reason, hit.reason
    # the hand itself is the planner's to check: without the points both lines are clear
    assert approach(planner, plain, None).ok


def test_a_move_request_naming_the_grasp_ends_at_those_joints(model, params, pregrasp_goals):
    named, plain = pregrasp_goals
    sent = MoveRequest(target=pregrasp_pose().tolist(), obstacles=seen_side_points().astype(np.float32),
                       then_linear_to=grasp_pose().tolist())
    request = decode(*encode(sent), MoveRequest)
    assert np.allclose(request.then_linear_to, grasp_pose())
    for then, goal in ((request.then_linear_to, named), (None, plain)):
        service = virtual_arm_service(model, params, SECOND_VIEW_JOINTS_RAD)
        result = service.move(request.model_copy(update={"then_linear_to": then}))
        assert result.ok, result.reason
        assert np.allclose(service.backend.joint_state().positions, goal, atol=1e-6)
    skewed = grasp_pose()
    skewed[:3, :3] *= 1.1
    with pytest.raises(ValueError):
        MoveRequest(target=pregrasp_pose().tolist(), then_linear_to=skewed.tolist())


def contacts_with_box(world: SimWorld) -> set[str]:
    box_id = world.object_entity.get_per_scene_id()
    touching = set()
    for contact in world.scene.physx_system.get_contacts():
        ids = [body.entity.get_per_scene_id() for body in contact.bodies]
        if box_id in ids and sum(np.linalg.norm(pt.impulse) for pt in contact.points) > 1e-6:
            touching.add(contact.bodies[1 - ids.index(box_id)].entity.name)
    return touching - {"table"}


def executed_approach(world: SimWorld, planner, model, params, q: np.ndarray):
    """The straight approach from the pre-grasp joints ``q``, executed in SAPIEN: (the arm's result,
    the robot links touching the box after it)."""
    world.reset("oatmeal_box", seed=0, pose=box_pose())
    world.set_arm_qpos(q, gripper_width_m=OPENING_M)
    path = approach(planner, q, None)
    assert path.ok, path.reason
    vmax, amax = joint_limits(model, params, 0.3)
    traj = time_parameterize(path.waypoints, vmax, amax, params.trajectory_dt_s)
    return world.execute(traj.times, traj.positions), contacts_with_box(world)


def test_in_physics_the_arm_reaches_the_grasp_from_that_pregrasp(model, params, planner, pregrasp_goals):
    named, plain = pregrasp_goals
    world = SimWorld(render=False)
    reached, touching = executed_approach(world, planner, model, params, named)
    assert reached.ok and not touching, (reached.reason, touching)
    assert np.linalg.norm(world.tcp_pose()[:3, 3] - GRASP_TCP_M) < 0.002
    blocked, touching = executed_approach(world, planner, model, params, plain)
    assert not blocked.ok and "upper_arm_link" in touching, (blocked.reason, touching)
