"""Full grasp episodes through real processes over real Zenoh, read back from their recordings."""

from __future__ import annotations

import json
import zlib

import numpy as np
import pytest
from rerun.chunk import RrdReader

from tests.common.inbox import Inbox
from zgrasp.bench.cameras import RandomSurveyParams, arm_reaches_sensor_pose, random_survey_pose
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeRequest, EpisodeResult, FrameRequest, GraspPlan, NextView, NoGrasp, PointCloud
from zgrasp.common.transport import RemoteError, request, subscribe
from zgrasp.stack import Stack, free_loopback_endpoint

EPISODE_TIMEOUT_S = 300.0
RECORDED = ("sim", "camera", "planner", "arm", "gripper", "executive")


def run(client, stack, runs_dir, **kw) -> EpisodeResult:
    req = EpisodeRequest(runs_dir=str(runs_dir), **kw)
    return request(client, Keys(stack.robot).executive_run, req, EpisodeResult, timeout_s=EPISODE_TIMEOUT_S)


def entities(rrd_path) -> dict[str, list]:
    """``{entity path: [column names]}`` of the recording store of an .rrd file."""
    store = RrdReader(rrd_path).store()
    found: dict[str, list] = {}
    for col in store.schema():
        path = getattr(col, "entity_path", None)
        if path:
            found.setdefault(path, []).append(col.name)
    return found


def column(rrd_path, entity: str, component: str) -> list:
    """All logged values of one component of one entity, in log order."""
    values = []
    for chunk in RrdReader(rrd_path).stream():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith(component):
                values.extend(batch.column(name).to_pylist())
    return values


@pytest.fixture(scope="module")
def water_bottle(client, stack, tmp_path_factory):
    """One episode on the water bottle, with every cloud the camera published captured on the side."""
    runs_dir = tmp_path_factory.mktemp("runs")
    clouds: list[PointCloud] = []
    sub = subscribe(client, Keys(stack.robot).camera_cloud, PointCloud, clouds.append)
    result = run(client, stack, runs_dir, object="water_bottle", seed=0)
    sub.undeclare()
    return result, runs_dir, clouds


def test_episode_succeeds_and_writes_its_result(water_bottle):
    result, runs_dir, _ = water_bottle
    assert result.success, f"{result.failure_phase}: {result.failure_reason}"
    assert 1 <= result.views_used <= 2
    on_disk = json.loads((runs_dir / result.episode_id / "result.json").read_text())
    assert on_disk == result.header_fields()
    index = [json.loads(line) for line in (runs_dir / "index.jsonl").read_text().splitlines()]
    assert [row["episode_id"] for row in index] == [result.episode_id]
    for phase in ("reset", "survey", "look", "plan", "pregrasp", "approach", "close", "lift", "verdict"):
        assert result.phase_times_s.get(phase, 0) > 0, phase
    assert result.verdict["held"] and result.verdict["object_height_m"] > 0.1


def test_recording_holds_every_service(water_bottle):
    result, runs_dir, clouds = water_bottle
    rrd = runs_dir / result.episode_id / "episode.rrd"
    assert result.recording == str(rrd) and rrd.exists()
    found = entities(rrd)
    for service in RECORDED:
        assert any(p.startswith(f"/{service}/") for p in found), f"nothing logged by {service}: {sorted(found)}"
    for needed in ("/camera/sensor/cloud", "/planner/world/grasp", "/planner/xoy/concave_hull",
                   "/planner/force_balance/delta", "/arm/trajectory/tcp_path", "/gripper/width_m", "/executive/events",
                   "/sim/object/mesh", "/sim/verdict"):
        assert needed in found, needed
    assert RrdReader(rrd).blueprints(), "no blueprint in the recording"


def test_recorded_cloud_sizes_and_grasp_match_the_messages(water_bottle):
    result, runs_dir, clouds = water_bottle
    rrd = runs_dir / result.episode_id / "episode.rrd"
    assert len(clouds) == result.views_used
    logged = column(rrd, "/camera/sensor/cloud", "positions")
    assert len(logged) == len(clouds)
    for pts, cloud in zip(logged, clouds):
        finite = np.isfinite(cloud.points.reshape(-1, 3)).all(axis=1).sum()
        assert 0 < len(pts) <= finite
        assert len(pts) >= min(finite, 60000) // 2
    grasp_T = np.asarray(result.plan["T_world_tcp"])
    translations = column(rrd, "/planner/world/grasp", "translation")
    assert translations, "grasp transform not logged"
    np.testing.assert_allclose(np.ravel(translations[-1]), grasp_T[:3, 3], atol=1e-5)


def test_the_free_moves_kept_clear_of_what_the_plan_saw(water_bottle):
    """The executive sent the plan's obstacles with its free moves and the grasp's straight approach,
    and the arm planned around them: each move's obstacle points are in the arm's recording, those of
    the pre-grasp and the approach on the bottle."""
    result, runs_dir, _ = water_bottle
    moves = column(runs_dir / result.episode_id / "episode.rrd", "/arm/trajectory/obstacles", "positions")
    seen = [np.asarray(points, float).reshape(-1, 3) for points in moves if len(points)]
    assert len(moves) >= 4 and seen, "no move carried obstacles"     # survey, pre-grasp, approach, lift at least
    carried = [len(points) > 0 for points in moves]
    # the straight approach carries them too (approach_avoids_obstacles): the arm checks its links on that line
    assert any(first and second for first, second in zip(carried, carried[1:])), carried
    bottle = np.asarray(result.ground_truth["reset"]["T_world_object"])
    for points in seen:
        off_axis = np.linalg.norm(points[:, :2] - bottle[:2, 3], axis=1)
        assert off_axis.max() < 0.036 + 0.015 and points[:, 2].max() < 0.232 + 0.015


def test_a_lift_the_arm_refuses_as_a_straight_line_is_made_by_a_free_move(client, stack, runs_dir):
    """A train-split shape from its bench episode's random survey view (``procedural:train:200:3000``,
    seed 0, ``--cameras random``): grasped, the straight 15 cm lift had the forearm meet the wrist
    camera on the way and the arm refused it, which failed the episode with the object in the hand.
    The executive now lifts to the same pose by a free move, and the object is held."""
    seed = 1235690334
    survey = random_survey_pose(RandomSurveyParams(), [0.22, 0.0, 0.58], [0.5, 0.0, 0.0], seed, arm_reaches_sensor_pose())
    result = run(client, stack, runs_dir, object="proc-train-3060", seed=seed, survey_pose=survey.tolist())
    events = [str(e) for e in column(runs_dir / result.episode_id / "episode.rrd", "/executive/events", "text")]
    assert any("the straight lift refused (collision" in e and "lifting by a free move" in e for e in events), events
    assert result.success, f"{result.failure_phase}: {result.failure_reason}"


def test_cloud_reaches_the_planner_intact(client, stack):
    """Bytes (crc32), seq and stamp the planner reports equal what the camera published."""
    keys = Keys(stack.robot)
    clouds = Inbox(client, keys.camera_cloud, PointCloud)
    headers: list[PointCloud] = []
    try:
        # a capture published before the subscription reached the router is missed: capture again
        clouds.wait_until_live(lambda: headers.append(
            request(client, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=30.0)), timeout_s=120.0, retry_s=5.0)
        header = headers[-1]
        cloud = clouds.wait_for(lambda c: c.seq == header.seq, timeout_s=30.0)
    finally:
        clouds.close()
    assert cloud is not None, f"cloud {header.seq} never arrived (got {[c.seq for c in clouds.messages]})"
    assert cloud.points.shape == (480, 640, 3) and cloud.points.dtype == np.float32
    assert header.T_world_sensor == cloud.T_world_sensor and header.stamp == cloud.stamp
    reply = request(client, keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=header.seq),
                    (GraspPlan, NextView, NoGrasp), timeout_s=30.0)
    assert reply.cloud_seq == cloud.seq
    assert reply.cloud_stamp == cloud.stamp
    assert reply.cloud_crc32 == zlib.crc32(cloud.points.tobytes())


def test_flat_box_needs_and_uses_a_second_view_with_the_papers_planner(client, stack, runs_dir):
    """The paper's planner scans only across the principal axis: a flat box seen face-on needs step H."""
    result = run(client, stack, runs_dir, object="flat_box", seed=0, planner="force_balance")
    assert result.success, f"{result.failure_phase}: {result.failure_reason}"
    assert result.views_used == 2
    assert result.phase_times_s.get("next_view", 0) > 0


def test_flat_box_is_grasped_by_the_default_planner(client, stack, runs_dir):
    result = run(client, stack, runs_dir, object="flat_box", seed=0)
    assert result.success, f"{result.failure_phase}: {result.failure_reason}"
    assert result.views_used <= 2


def test_malformed_requests_get_error_replies_and_the_executive_keeps_serving(client, stack, runs_dir):
    keys = Keys(stack.robot)
    replies = list(client.get(keys.executive_run, payload=b"\x01\x02", timeout=10.0))
    assert len(replies) == 1 and replies[0].ok is None
    assert b"bad_request" in replies[0].err.payload.to_bytes()
    with pytest.raises(RemoteError) as e:
        request(client, keys.planner_plan, PointCloud(points=np.full((10, 3), np.nan, np.float32)),
                (GraspPlan, NextView, NoGrasp), timeout_s=10.0)
    assert e.value.code == "bad_cloud"
    result = run(client, stack, runs_dir, object="no_such_object", seed=0)
    assert not result.success and result.failure_phase == "reset" and "no_such_object" in result.failure_reason
    assert (runs_dir / result.episode_id / "result.json").exists()
    assert stack.dead() == []


def test_an_episode_looks_first_from_the_survey_pose_it_is_given(client, stack, runs_dir):
    """``survey_pose`` stands in for the executive's survey view (``grasp bench --cameras random``
    sends one per episode): the first cloud comes from there; one the arm cannot reach fails the
    episode in ``survey``, its result written."""
    wanted = random_survey_pose(RandomSurveyParams(), [0.22, 0.0, 0.58], [0.5, 0.0, 0.0], 4, arm_reaches_sensor_pose())
    clouds: list[PointCloud] = []
    sub = subscribe(client, Keys(stack.robot).camera_cloud, PointCloud, clouds.append)
    try:
        result = run(client, stack, runs_dir, object="water_bottle", seed=0, survey_pose=wanted.tolist())
    finally:
        sub.undeclare()
    assert result.phase_times_s.get("look", 0) > 0, f"{result.failure_phase}: {result.failure_reason}"
    first = np.asarray(clouds[0].T_world_sensor)
    np.testing.assert_allclose(first[:3, 3], wanted[:3, 3], atol=0.005)
    assert first[:3, 2] @ wanted[:3, 2] > np.cos(np.radians(1.0))
    far = wanted.copy()
    far[:3, 3] = [3.0, 0.0, 0.5]
    result = run(client, stack, runs_dir, object="water_bottle", seed=0, survey_pose=far.tolist())
    assert not result.success and result.failure_phase == "survey"
    assert (runs_dir / result.episode_id / "result.json").exists()


def test_missing_service_fails_the_episode_but_writes_its_result(tmp_path):
    """An executive alone: preflight names the missing services; result and recording are still written."""
    from zgrasp.episode import run_episode

    lonely = Stack(robot="lonely", router=free_loopback_endpoint(), services=("executive",), runs_dir=tmp_path)
    with lonely:
        result = run_episode(EpisodeRequest(object="box", runs_dir=str(tmp_path)), "lonely", lonely.router, timeout_s=60)
    assert not result.success and result.failure_phase == "preflight"
    for name in ("sim", "camera", "planner", "arm", "gripper"):
        assert name in result.failure_reason
    assert (tmp_path / result.episode_id / "result.json").exists()
    assert (tmp_path / result.episode_id / "episode.rrd").exists()
