"""Malformed requests to every queryable of a real stack, and malformed messages on every key the
services subscribe to: each request gets a `bad_request` reply naming the problem, no service
dies or logs a traceback, and each answers a good request afterwards."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.common.inbox import wait_matching
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    EpisodeEvent,
    EpisodeRequest,
    FrameRequest,
    GripperCommand,
    GripperDrive,
    GripperResult,
    GroundTruthRequest,
    JointState,
    JointTrajectory,
    MoveRequest,
    MoveResult,
    PointCloud,
    SceneReset,
    StateRequest,
    VerdictRequest,
    decode_error,
    plan_reply_types,
)
from zgrasp.common.transport import request

REQUESTS = 300
REPLY_S = 30.0  # bound on one reply on a loaded machine, not a timing assertion
QUERYABLES = {  # key relative to zgrasp/<robot>/ -> the request model it serves
    "executive/run": EpisodeRequest, "planner/plan": PointCloud, "camera/capture": FrameRequest,
    "arm/move": MoveRequest, "gripper/command": GripperCommand, "sim/depth": FrameRequest,
    "sim/arm/execute": JointTrajectory, "sim/arm/state": StateRequest, "sim/gripper/drive": GripperDrive,
    "sim/gripper/state": StateRequest, "sim/reset": SceneReset, "sim/ground_truth": GroundTruthRequest,
    "sim/verdict": VerdictRequest,
}
SUBSCRIBED = {"executive/events": EpisodeEvent, "camera/cloud": PointCloud, "arm/joint_states": JointState,
              "sim/joint_states": JointState}
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**70), max_value=2**70) | st.floats() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=5), children, max_size=3),
    max_leaves=12,
)


def header(model, **parts) -> dict:
    return {"schema": model.SCHEMA, "version": model.VERSION, "fields": {},
            "arrays": [{"name": n, "dtype": r.dtype, "shape": [0] * max(r.ndims), "offset": 0, "nbytes": 0}
                       for n, r in model.ARRAYS.items()], **parts}


def malformed(model) -> st.SearchStrategy[bytes]:
    """Attachments that can never be a valid ``model`` message."""
    as_json = lambda h: json.dumps(h).encode()  # noqa: E731
    return st.one_of(
        st.binary(min_size=1, max_size=40).filter(lambda b: not b.strip().startswith(b"{")),
        json_values.filter(lambda v: not isinstance(v, dict)).map(as_json),
        st.integers(1000, 100_000).map(lambda n: b'{"schema":"x","fields":' + b"[" * n + b"]" * n + b"}"),
        json_values.map(lambda v: as_json(header(model, fields={"zz_not_a_field": v}))),
        json_values.map(lambda v: as_json(header(model, arrays=[{"name": "zz", "shape": v}]))),
        json_values.filter(lambda v: v != model.VERSION).map(lambda v: as_json(header(model, version=v))),
        st.sampled_from([[2**32, 2**32, 3], [2**70, 3], [-1], "x"]).map(
            lambda shape: as_json(header(model, arrays=[{"name": "points", "dtype": "float32", "shape": shape,
                                                         "offset": 0, "nbytes": 12}]))),
    )


targets = st.sampled_from(sorted(QUERYABLES)).flatmap(lambda k: st.tuples(st.just(k), malformed(QUERYABLES[k]),
                                                                           st.binary(max_size=32)))


def test_every_queryable_answers_malformed_requests_with_bad_request_and_keeps_serving(stack, client):
    keys = Keys(stack.robot)
    codes: dict[str, int] = {}

    @settings(max_examples=REQUESTS, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(target=targets)
    def fuzz(target):
        relative, attachment, payload = target
        replies = list(client.get(f"{keys.prefix}/{relative}", payload=payload, attachment=attachment, timeout=REPLY_S))
        assert len(replies) == 1 and replies[0].ok is None, (relative, attachment[:80])
        err = decode_error(replies[0].err.payload.to_bytes())
        assert err.code == "bad_request" and err.message and "\n" not in err.message, (relative, err)
        codes[relative] = codes.get(relative, 0) + 1

    fuzz()
    assert set(codes) == set(QUERYABLES) and sum(codes.values()) >= REQUESTS * 0.9
    assert_services_answer(client, keys)
    assert stack.dead() == []


def test_malformed_publications_are_dropped_by_every_subscriber(stack, client):
    keys = Keys(stack.robot)
    for relative, model in SUBSCRIBED.items():
        pub = client.declare_publisher(f"{keys.prefix}/{relative}")
        assert wait_matching(pub, REPLY_S)
        for attachment in (b"\xff\xfe", b"[" * 50_000 + b"]" * 50_000, json.dumps(header(model, arrays=[7])).encode(),
                           json.dumps(header(model, fields={"zz": 1})).encode(), None):
            pub.put(b"\x00" * 7, attachment=attachment)
        pub.undeclare()
    assert_services_answer(client, keys)
    assert stack.dead() == []
    logs = "".join(p.read_text() for p in stack.log_dir.glob("*.log"))
    assert "Traceback" not in logs and "dropped malformed message" in logs


def assert_services_answer(client, keys: Keys) -> None:
    """A good request to each service gets its ordinary answer."""
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.5]  # beyond the UR5's reach: refused before any motion
    assert isinstance(request(client, keys.sim("arm/state"), StateRequest(), JointState, timeout_s=REPLY_S), JointState)
    assert request(client, keys.arm_move, MoveRequest(target=far.tolist()), MoveResult, timeout_s=REPLY_S).ok is False
    assert request(client, keys.gripper_command, GripperCommand(action="open"), GripperResult, timeout_s=REPLY_S).ok
    cloud = request(client, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=REPLY_S)
    reply = request(client, keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=cloud.seq),
                    tuple(plan_reply_types().values()), timeout_s=REPLY_S)
    assert reply.cloud_seq == cloud.seq
