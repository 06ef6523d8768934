"""A blocked approach on the real stack: the executive backs out and looks again.

An approach the arm stops short of its goal met something, most often the object, which may have
moved or fallen: the cloud the grasp came from no longer shows the scene. The executive backs out
along the approach to the pre-grasp pose and returns the sensor to where that cloud was taken, to
look again as the next view, or fails the episode when no view is left (trying the same cloud's
other grasps knocked objects over in the paper bench: 5 of its 6 episodes with a blocked approach
failed). Here the fingers, nearly closed, are driven down into a box's top: the real sim stops
them, the real arm service reports it.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.geometry import look_at, make_transform
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    FrameRequest,
    GripperCommand,
    JointState,
    PointCloud,
    StateRequest,
)
from zgrasp.common.robot_model import load_robot_model
from zgrasp.common.transport import request
from zgrasp.services.executive.episode import Episode, EpisodeFailed

TIMEOUT_S = 120.0
BOX_TOP_M = 0.12           # the library's "box" is 50 x 70 x 120 mm, standing
ROBOT = load_robot_model()


def tcp_now(client, keys: Keys) -> np.ndarray:
    state = request(client, keys.sim("arm/state"), StateRequest(), JointState, timeout_s=TIMEOUT_S)
    return ROBOT.tcp_pose(np.asarray(state.positions))


def press_into_the_box(ep: Episode, T_box: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """The fingers, 20 mm apart (narrower than the box), driven 3 cm down into its top: the TCP pose
    aimed at and the refusals."""
    down = np.diag([1.0, -1.0, -1.0])                                   # TCP z (approach) pointing down
    T_grasp = make_transform(down, T_box[:3, 3] + [0.0, 0.0, BOX_TOP_M - 0.03])
    ep._gripper(GripperCommand(action="open", width_m=0.02))
    refusals: list[str] = []
    assert ep._reach_grasp(T_grasp, refusals) is None
    return T_grasp, refusals


def test_a_blocked_approach_backs_out_to_the_pregrasp_and_asks_to_look_again(box_episode, client):
    ep, keys, T_box = box_episode
    T_grasp, refusals = press_into_the_box(ep, T_box)
    assert ep._blocked
    assert len(refusals) == 1 and refusals[0].startswith("approach execution_failed"), refusals
    pregrasp = T_grasp @ make_transform(np.eye(3), np.array([0.0, 0.0, -ep.ctx.params.pregrasp_offset_m]))
    assert np.linalg.norm(tcp_now(client, keys)[:3, 3] - pregrasp[:3, 3]) < 0.005    # backed out, not left pressing


def test_without_looking_again_the_hand_stays_down_and_tries_the_turned_twin(box_episode, client):
    ep, keys, T_box = box_episode
    ep.ctx.params = ep.ctx.params.model_copy(update={"look_again_after_blocked_approach": False})
    T_grasp, refusals = press_into_the_box(ep, T_box)
    assert not ep._blocked
    assert [r.split(":")[0] for r in refusals] == ["approach execution_failed"] * 2, refusals
    pregrasp_z = T_grasp[2, 3] + ep.ctx.params.pregrasp_offset_m
    assert tcp_now(client, keys)[2, 3] < pregrasp_z - 0.03          # still down on the box, not backed out


def test_looking_again_returns_the_sensor_to_the_last_clouds_pose_or_fails_without_a_view(box_episode, client):
    ep, keys, _ = box_episode
    p = ep.ctx.params
    survey = look_at(np.array(p.survey_eye_m), np.array(p.survey_target_m), np.array(p.survey_up_hint))
    assert np.linalg.norm(tcp_now(client, keys)[:3, 3] - survey[:3, 3]) > 0.05   # the reset left the arm at home
    ep._look_again_from(survey, True, ["approach execution_failed: blocked"])
    cloud = request(client, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=TIMEOUT_S)
    assert np.linalg.norm(np.asarray(cloud.T_world_sensor)[:3, 3] - survey[:3, 3]) < 0.002
    with pytest.raises(EpisodeFailed, match="no view is left to look again"):
        ep._look_again_from(survey, False, ["approach execution_failed: blocked"])
