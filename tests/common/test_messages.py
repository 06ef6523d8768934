"""The wire format: round trips, and every malformed input refused with one clear line."""

import json

import numpy as np
import pytest

from zgrasp.common.messages import (
    DepthFrame,
    EpisodeRequest,
    EpisodeResult,
    GraspPlan,
    JointState,
    MessageError,
    MoveRequest,
    MoveResult,
    PointCloud,
    decode,
    encode,
)


def cloud(shape=(48, 64, 3)) -> PointCloud:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=shape).astype(np.float32)
    if pts.size:
        pts.reshape(-1, 3)[0] = np.nan
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    return PointCloud(points=pts, T_world_sensor=T.tolist(), stamp=12.5, seq=7)


def test_point_cloud_round_trip_keeps_bytes_pose_stamp_seq():
    msg = cloud()
    back = decode(*encode(msg), PointCloud)
    assert back.points.tobytes() == msg.points.tobytes()
    assert back.points.shape == msg.points.shape and back.points.dtype == np.float32
    assert back.T_world_sensor == msg.T_world_sensor
    assert (back.stamp, back.seq) == (12.5, 7)


def test_unorganised_and_empty_clouds_round_trip():
    for shape in [(100, 3), (0, 3)]:
        back = decode(*encode(cloud(shape)), PointCloud)
        assert back.points.shape == shape


def test_json_only_message_round_trips():
    msg = MoveResult(ok=False, code="collision", reason="all 8 IK solutions collide", waypoints=3)
    assert decode(*encode(msg), MoveResult) == msg


def test_a_plan_round_trips_with_and_without_its_obstacles():
    T = np.eye(4).tolist()
    for obstacles in (np.zeros((0, 3), np.float32), np.arange(12, dtype=np.float32).reshape(4, 3) / 10):
        msg = GraspPlan(T_world_tcp=T, width=0.05, opening=0.06, xoy_angle=0.01, xoz_diff=0.001, timing_ms={"total": 3.0},
                        obstacles=obstacles)
        back = decode(*encode(msg), GraspPlan)
        assert back.header_fields() == msg.header_fields()
        assert back.obstacles.dtype == np.float32 and np.array_equal(back.obstacles, obstacles)


@pytest.mark.parametrize("mutate, needle", [
    (lambda p, a: (p[:-8], a), "past the end"),
    (lambda p, a: (p, b""), "missing header"),
    (lambda p, a: (p, b"{not json"), "not JSON"),
    (lambda p, a: (p, a.replace(b"zgrasp/PointCloud", b"zgrasp/Other")), "expected schema"),
    (lambda p, a: (p, a.replace(b'"version":1', b'"version":9')), "version"),
    (lambda p, a: (p, a.replace(b'"float32"', b'"object"')), "not allowed"),
    (lambda p, a: (p, a.replace(b'"shape":[48,64,3]', b'"shape":[48,64,4]')), "bytes"),
])
def test_malformed_point_cloud_is_refused(mutate, needle):
    payload, attachment = encode(cloud())
    with pytest.raises(MessageError, match=needle):
        decode(*mutate(payload, attachment), PointCloud)


def test_wrong_dtype_and_non_rigid_pose_are_refused():
    payload, attachment = encode(cloud())
    header = json.loads(attachment)
    scaled = np.eye(4)
    scaled[:3, :3] *= 2
    header["fields"]["T_world_sensor"] = scaled.tolist()
    with pytest.raises(MessageError, match="orthonormal"):
        decode(payload, json.dumps(header).encode(), PointCloud)
    with pytest.raises(ValueError, match="float32"):
        PointCloud(points=np.zeros((4, 3), np.float64))
    with pytest.raises(ValueError, match="end in shape"):
        PointCloud(points=np.zeros((4, 2), np.float32))


def test_unknown_fields_and_bad_literals_are_refused():
    msg = MoveRequest(target=np.eye(4).tolist())
    payload, attachment = encode(msg)
    header = json.loads(attachment)
    header["fields"]["frame"] = "elbow"
    with pytest.raises(MessageError, match="frame"):
        decode(payload, json.dumps(header).encode(), MoveRequest)
    header["fields"]["frame"], header["fields"]["bogus"] = "tcp", 1
    with pytest.raises(MessageError, match="bogus"):
        decode(payload, json.dumps(header).encode(), MoveRequest)


def test_an_episode_requests_survey_pose_is_a_rigid_pose_or_refused():
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.2, 0.5]
    req = EpisodeRequest(object="box", survey_pose=T.tolist())
    assert decode(*encode(req), EpisodeRequest).survey_pose == T.tolist()
    assert decode(*encode(EpisodeRequest(object="box")), EpisodeRequest).survey_pose is None
    payload, attachment = encode(req)
    header = json.loads(attachment)
    scaled = np.eye(4)
    scaled[:3, :3] *= 2
    for bad, needle in ((scaled.tolist(), "orthonormal"), ([[1.0, 0.0], [0.0, 1.0]], "4x4"),
                        ([[float("nan")] * 4] * 4, "NaN")):
        header["fields"]["survey_pose"] = bad
        with pytest.raises(MessageError, match=needle):
            decode(payload, json.dumps(header).encode(), EpisodeRequest)


def test_other_messages_round_trip():
    js = JointState(names=list("abcdef"), positions=np.arange(6.0), velocities=np.zeros(6), stamp=1.0)
    assert np.array_equal(decode(*encode(js), JointState).positions, js.positions)
    df = DepthFrame(depth=np.ones((3, 4), np.float32), fx=500, fy=500, cx=2, cy=1.5, stamp=0, seq=1)
    assert decode(*encode(df), DepthFrame).depth.shape == (3, 4)
    er = EpisodeResult(episode_id="e", object="box", seed=1, success=False, failure_reason="x")
    assert decode(*encode(er), EpisodeResult) == er


def test_header_floats_read_back_as_sent_nan_and_infinities_included():
    """The header is written by pydantic's serializer: it must read back exactly as ``json.dumps``
    of the fields would, NaN and infinities as themselves (not null, which would not validate)."""
    from zgrasp.common.messages.planning import RankedGrasp

    T = np.eye(4)
    T[:3, 3] = [0.1, -0.25, 1e-7]
    parts = {"xoy_delta": 0.1 + 0.2, "friction": float("inf"), "com_offset": float("nan"), "tiny": 5e-324}
    ranked = RankedGrasp(T_world_tcp=T.tolist(), width=0.05, opening=0.06, xoy_angle=-0.0, xoz_diff=1e-5,
                         score=0.5, score_parts=parts)
    msg = GraspPlan(T_world_tcp=T.tolist(), width=0.05, opening=0.06, xoy_angle=0.01, xoz_diff=0.001,
                    timing_ms={"total": float("nan"), "acquire": 3.0}, grasps=[ranked])
    payload, attachment = encode(msg)
    assert repr(json.loads(attachment)["fields"]) == repr(json.loads(json.dumps(msg.header_fields())))
    back = decode(payload, attachment, GraspPlan)
    assert repr(back.header_fields()) == repr(msg.header_fields())
    assert back.grasps[0].score_parts["friction"] == float("inf") and np.isnan(back.timing_ms["total"])


def test_a_wire_array_is_sent_as_its_own_memory_and_anything_else_is_copied():
    """A cloud the camera deprojects into a wire array goes out without a copy of its points;
    a view of part of one, or a plain array, is copied as before. Both read back the same."""
    from zgrasp.common.messages import wire_array
    from zgrasp.services.camera.depth import depth_to_points

    depth = np.random.default_rng(1).uniform(0.3, 1.2, size=(6, 8)).astype(np.float32)
    points = depth_to_points(depth, 50.0, 50.0, 4.0, 3.0)
    payload, attachment = encode(PointCloud(points=points))
    assert isinstance(payload, bytearray) and np.shares_memory(np.frombuffer(payload, np.float32), points)
    assert decode(bytes(payload), attachment, PointCloud).points.tobytes() == points.tobytes()
    part = points[1:3]
    payload, attachment = encode(PointCloud(points=part))
    assert isinstance(payload, bytes) and decode(payload, attachment, PointCloud).points.tobytes() == part.tobytes()
    fresh = wire_array((4, 3), "float32")
    assert fresh.dtype == np.float32 and not fresh.any() and isinstance(encode(PointCloud(points=fresh))[0], bytearray)
