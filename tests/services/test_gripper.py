"""The gripper service over real Zenoh, on the shared stack's sim: open, close, the width and force
limits of the gripper spec, object detection on a real grasp, and bad commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.common.inbox import Inbox
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    GripperCommand,
    GripperResult,
    GripperState,
    GroundTruth,
    GroundTruthRequest,
    MoveRequest,
    MoveResult,
    SceneInfo,
    SceneReset,
    encode,
)
from zgrasp.common.transport import RemoteError, request
from zgrasp.services.sim.kinematics import top_down_tcp
from zgrasp.services.sim.objects import get_object

SPEC = load_gripper_spec()
WIDTH_TOL_M = 0.001
TIMEOUT_S = 60.0


@pytest.fixture(scope="module")
def gripper(client, stack):
    """The stack with the box on the table and the arm at home; a live subscription to the gripper state."""
    keys = Keys(stack.robot)
    request(client, keys.sim("reset"), SceneReset(object="box", seed=1), SceneInfo, timeout_s=120.0)
    states = Inbox(client, keys.gripper_state, GripperState)
    states.wait_until_live(lambda: command(client, keys, "open"), TIMEOUT_S, retry_s=2.0)
    yield client, keys, states
    states.close()
    request(client, keys.sim("reset"), SceneReset(object="box", seed=1), SceneInfo, timeout_s=120.0)


def command(client, keys, action, **kw) -> GripperResult:
    return request(client, keys.gripper_command, GripperCommand(action=action, **kw), GripperResult, timeout_s=TIMEOUT_S)


def last_seq(states: Inbox) -> int:
    return max((s.seq for s in states.messages), default=-1)


def published_after(states: Inbox, seq: int) -> GripperState:
    """The first gripper state published with a sequence number after ``seq``."""
    state = states.wait_for(lambda s: s.seq > seq, TIMEOUT_S)
    assert state is not None, "no gripper state published after the command"
    return state


def test_open_to_a_width_and_fully_and_never_past_the_spec(gripper):
    client, keys, states = gripper
    for asked, expected in ((0.04, 0.04), (None, SPEC.max_opening_m), (0.2, SPEC.max_opening_m)):
        seen = last_seq(states)
        r = command(client, keys, "open", **({} if asked is None else {"width_m": asked}))
        assert r.ok and not r.object_detected and r.width_m == pytest.approx(expected, abs=WIDTH_TOL_M), (asked, r)
        assert published_after(states, seen).width_m == pytest.approx(r.width_m, abs=1e-6)


def test_close_on_nothing_is_reported_and_force_is_capped(gripper):
    client, keys, states = gripper
    command(client, keys, "open")
    seen = last_seq(states)
    r = command(client, keys, "close", force_n=10 * SPEC.max_force_n)   # over the spec: capped, not refused
    assert r.ok and not r.object_detected and r.width_m < 0.002 and r.reason == "closed on nothing"
    state = published_after(states, seen)
    assert not state.object_detected and state.force_n <= SPEC.max_force_n
    command(client, keys, "open")
    r = command(client, keys, "close")                                   # the service's default force
    assert r.ok and not r.object_detected and r.width_m < 0.002


def test_closing_on_the_box_detects_it_at_its_width(gripper):
    """A top-down grasp on the box from its true pose (the sim's ground truth, hinted grasp)."""
    client, keys, _ = gripper
    truth = request(client, keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth, timeout_s=TIMEOUT_S)
    T_obj = np.asarray(truth.T_world_object)
    hint = get_object("box").grasp_hint
    centre = T_obj @ np.array([0.0, 0.0, hint.tcp_z_m, 1.0])
    yaw = Rotation.from_matrix(T_obj[:3, :3]).as_euler("zyx")[0] + hint.closing_yaw_rad
    closing_m = 0.05 if abs(np.cos(hint.closing_yaw_rad)) > 0.5 else 0.07   # the box is 50 x 70 mm (x, y)
    command(client, keys, "open")
    for twin in (yaw, yaw + np.pi):
        T = top_down_tcp(centre[:3], twin)
        above = T.copy()
        above[2, 3] += 0.08
        if request(client, keys.arm_move, MoveRequest(target=above.tolist()), MoveResult, timeout_s=TIMEOUT_S).ok:
            break
    else:
        pytest.fail("the arm reaches neither twin of the hinted grasp")
    down = request(client, keys.arm_move, MoveRequest(target=T.tolist(), motion="linear", speed_scale=0.3,
                                                       allow_contact=True), MoveResult, timeout_s=TIMEOUT_S)
    assert down.ok, down
    r = command(client, keys, "close", force_n=20.0)
    assert r.ok and r.object_detected and r.reason == "", r
    assert r.width_m == pytest.approx(closing_m, abs=0.004)
    opened = command(client, keys, "open")
    assert opened.ok and not opened.object_detected and opened.width_m > closing_m


@pytest.mark.parametrize("fields, needle", [
    ({"action": "squeeze"}, "action"),
    ({"action": "open", "width_m": -0.01}, "width_m"),
    ({"action": "close", "force_n": 0.0}, "force_n"),
    ({"action": "close", "bogus": 1}, "bogus"),
])
def test_malformed_commands_get_bad_request(gripper, fields, needle):
    client, keys, _ = gripper
    payload, attachment = encode(GripperCommand(action="open"))
    header = json.loads(attachment)
    header["fields"] = fields
    replies = list(client.get(keys.gripper_command, payload=payload, attachment=json.dumps(header).encode(),
                              timeout=TIMEOUT_S))
    assert len(replies) == 1 and replies[0].ok is None
    err = json.loads(replies[0].err.payload.to_bytes())
    assert err["code"] == "bad_request" and needle in err["message"], err


def test_an_impossible_close_width_is_refused_and_the_gripper_keeps_serving(gripper, stack):
    client, keys, _ = gripper
    with pytest.raises(RemoteError) as e:
        command(client, keys, "close", width_m=SPEC.max_opening_m + 0.05)
    assert e.value.code == "bad_gripper_command" and "width" in e.value.message
    assert command(client, keys, "open").ok
    assert "gripper" not in stack.dead()


