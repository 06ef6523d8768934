"""A free move keeps the arm clear of what the plan saw on the table (issue 8, physics from random views).

From a random survey view of the paper's sport water bottle (bench seed 3, pose 18), the nearest
IK solution of a pre-grasp 10 cm above the bottle's neck had the upper arm low across the table:
the arm's joint path there put it 44 mm into the bottle, which fell over before the hand came
down. The arm checked its links against the table and itself only. A move request now carries the
plan's obstacle points and the arm plans its path and goal clear of them; points on the arm's own
links, where it stands, are the arm seen by its own camera and are dropped first.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.common.geometry import make_transform, point_segment_distance
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.messages import MoveRequest
from zgrasp.common.messages.codec import MessageError, decode, encode
from zgrasp.common.messages.motion import MAX_OBSTACLE_POINTS
from zgrasp.services.arm.backends import ArmContext, LimitedBackend
from zgrasp.services.arm.backends.virtual import VirtualArm, VirtualArmConfig
from zgrasp.services.arm.collision import CollisionModel, densify, points_gaps
from zgrasp.services.arm.ik import ArmKinematics
from zgrasp.services.arm.service import ArmService
from zgrasp.services.arm.trajectory import MotionPlanner
from zgrasp.services.sim.objects import get_object

# that episode (world, m): the sensor's random survey view, the bottle's pose, the planned grasp
LOOK_ROTATION = np.array([[-0.7091, -0.6398, 0.2965], [-0.7051, 0.6434, -0.2982], [0.0, -0.4205, -0.9073]])
LOOK_EYE_M = (0.3027, 0.1984, 0.6036)
BOTTLE_XY_M, BOTTLE_YAW_RAD = (0.433663, 0.147349), np.arctan2(-0.762115, 0.647441)
GRASP_ROTATION = np.array([[-0.943643, 0.330965, 0.0], [0.330965, 0.943643, 0.0], [0.0, 0.0, -1.0]])  # the twin tried first
GRASP_TCP_M = (0.433735, 0.146808, 0.218913)
PREGRASP_BACK_M = 0.10


def rigid(rotation: np.ndarray, translation) -> np.ndarray:
    u, _, vt = np.linalg.svd(rotation)
    return make_transform(u @ vt, np.asarray(translation, float))


@pytest.fixture(scope="module")
def collision(model, params):
    return CollisionModel(model, load_gripper_spec(), params, ArmKinematics(model, params))


@pytest.fixture(scope="module")
def planner(model, params, collision):
    return MotionPlanner(collision.kin, collision, params)


@pytest.fixture(scope="module")
def look_joints(model, planner):
    plan = planner.plan(np.asarray(model.home_joints_rad, float), rigid(LOOK_ROTATION, LOOK_EYE_M), model.T_flange_sensor)
    assert plan.ok, plan.reason
    return plan.goal


@pytest.fixture(scope="module")
def bottle_points():
    """The bottle's true surface where it stood (world, m): 3000 points."""
    mesh = get_object("water_bottle").visual_mesh()
    points, _ = trimesh.sample.sample_surface(mesh, 3000, seed=0)
    c, s = np.cos(BOTTLE_YAW_RAD), np.sin(BOTTLE_YAW_RAD)
    T = make_transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), np.array([*BOTTLE_XY_M, 0.0]))
    return points @ T[:3, :3].T + T[:3, 3]


def pregrasp() -> np.ndarray:
    return rigid(GRASP_ROTATION, GRASP_TCP_M) @ make_transform(np.eye(3), np.array([0.0, 0.0, -PREGRASP_BACK_M]))


def least_gap_m(collision: CollisionModel, joints: np.ndarray, points: np.ndarray) -> float:
    A, B = collision.capsules(np.atleast_2d(joints))
    return float((point_segment_distance(points, A, B).min(axis=-1) - collision.radii).min())


def test_the_free_path_to_the_pregrasp_goes_through_the_bottle_unless_told_of_it(model, planner, collision,
                                                                                 look_joints, bottle_points):
    blind = planner.plan(look_joints, pregrasp(), motion="free")
    assert blind.ok, blind.reason
    assert least_gap_m(collision, densify(blind.waypoints, 0.02), bottle_points) < -0.02
    seen = planner.plan(look_joints, pregrasp(), motion="free", points=bottle_points)
    assert seen.ok, seen.reason
    path = densify(seen.waypoints, collision.params.collision_check_step_rad)
    assert least_gap_m(collision, path, bottle_points) >= collision.params.obstacle_margin_m


def virtual_arm_service(model, params, joints) -> ArmService:
    config = VirtualArmConfig(start_joints_rad=list(np.asarray(joints, float)))
    virtual = VirtualArm(config, ArmContext(None, None, params, model))
    return ArmService(model, load_gripper_spec(), params, LimitedBackend(virtual, model, params))


def test_a_move_request_with_the_scene_ends_clear_of_it(model, params, collision, look_joints, bottle_points):
    obstacles = bottle_points.astype(np.float32)
    request = decode(*encode(MoveRequest(target=pregrasp().tolist(), obstacles=obstacles)), MoveRequest)
    assert np.array_equal(request.obstacles, obstacles)
    blind = virtual_arm_service(model, params, look_joints)
    assert blind.move(MoveRequest(target=pregrasp().tolist())).ok
    blind_end = np.asarray(blind.backend.joint_state().positions, float)
    assert least_gap_m(collision, blind_end, bottle_points) < 0.0    # the arm's goal itself was in the bottle
    service = virtual_arm_service(model, params, look_joints)
    result = service.move(request)
    assert result.ok, result.reason
    end = np.asarray(service.backend.joint_state().positions, float)
    assert least_gap_m(collision, end, bottle_points) >= params.obstacle_margin_m


def test_the_arm_seen_by_its_own_camera_is_not_an_obstacle(model, params, collision, look_joints):
    A, B = collision.capsules(look_joints[None])
    on_links = (A[0] + 0.5 * (B[0] - A[0]))[:8]      # a point on the axis of each arm link where it stands
    assert len(collision.outside_arm(on_links, look_joints)) == 0
    far = np.array([[0.6, -0.4, 0.05]])
    assert np.array_equal(collision.outside_arm(far, look_joints), far)
    result = virtual_arm_service(model, params, look_joints).move(
        MoveRequest(target=pregrasp().tolist(), obstacles=on_links.astype(np.float32)))
    assert result.ok, result.reason


def test_bad_obstacles_get_a_clear_error(model, params, look_joints):
    bad = np.array([[0.5, 0.0, np.nan]], np.float32)
    result = virtual_arm_service(model, params, look_joints).move(MoveRequest(target=pregrasp().tolist(), obstacles=bad))
    assert not result.ok and result.code == "bad_request" and "not finite" in result.reason
    with pytest.raises(ValueError, match="over the cap"):
        MoveRequest(target=pregrasp().tolist(), obstacles=np.zeros((MAX_OBSTACLE_POINTS + 1, 3), np.float32))
    payload, attachment = encode(MoveRequest(target=pregrasp().tolist(), obstacles=np.zeros((4, 3), np.float32)))
    with pytest.raises(MessageError, match="obstacles"):     # a header whose array is not (N, 3)
        decode(payload, attachment.replace(b'"shape":[4,3]', b'"shape":[3,4]'), MoveRequest)


def test_far_capsules_get_a_bound_below_their_true_gap_and_near_ones_the_exact_gap():
    rng = np.random.default_rng(0)
    points = rng.normal((0.5, 0.0, 0.1), 0.04, (400, 3))
    A = rng.uniform(-0.5, 1.0, (60, 13, 3))
    B = A + rng.normal(0.0, 0.1, (60, 13, 3))
    radii = rng.uniform(0.01, 0.08, 13)
    exact = point_segment_distance(points, A, B).min(axis=-1) - radii
    gaps = points_gaps(points, A, B, radii)
    assert np.all(gaps <= exact + 1e-12)
    near = exact <= 0.05
    assert near.any() and np.allclose(gaps[near], exact[near])
    assert np.all(gaps[~near] > 0.0)
