"""The ranked lists on the wire and in the executive: a real plan's ranked grasps and views survive
the message codec, and the executive takes them one by one (best first)."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.messages import GraspPlan, NextView, PointCloud
from zgrasp.common.messages.codec import decode, encode
from zgrasp.services.executive.episode import ranked_plans, ranked_views
from zgrasp.services.planner.service import to_reply

from . import scenes as S
from . import shapes as P
from .conftest import TABLE_HEIGHT as TH
from .conftest import render


@pytest.fixture(scope="module")
def bottle_plan(params):
    scene, cam = P.bottle_scene()
    points, T = render(scene, cam)
    return points, T, P.plan(points, T, params)


def test_ranked_grasps_survive_the_wire_and_come_out_best_first(bottle_plan):
    points, T, result = bottle_plan
    reply = to_reply(result, PointCloud(points=points, T_world_sensor=T.tolist()))
    back = decode(*encode(reply), GraspPlan)
    assert len(back.grasps) == len(result.ranked_grasps) >= 5
    plans = ranked_plans(back)
    assert [p.T_world_tcp for p in plans] == [g.T_world_tcp.tolist() for g in result.ranked_grasps]
    assert plans[0].T_world_tcp == back.T_world_tcp                  # the best is the top-level grasp
    assert [p.opening for p in plans] == [g.opening_m for g in result.ranked_grasps]
    assert P.ranked_in_order([g.approach for g in back.grasps], [g.score for g in back.grasps])


def test_ranked_views_survive_the_wire_and_come_out_best_first(params):
    scene = S.Scene([S.on_table(S.box((0.20, 0.15, 0.10)), TH)], TH)   # wider than the hand every way
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.05), 0.5, 30, 0))
    result = P.plan(points, T, params)
    assert result.kind == "next_view", result.reason
    reply = to_reply(result, PointCloud(points=points, T_world_sensor=T.tolist()))
    back = decode(*encode(reply), NextView)
    views = ranked_views(back)
    assert len(views) == len(result.ranked_views) >= 4
    assert views[0].T_world_sensor == back.T_world_sensor
    positions = np.array([np.asarray(v.T_world_sensor)[:3, 3] for v in views])
    assert len(np.unique(positions.round(4), axis=0)) == len(views)     # distinct sensor poses
    assert np.all(positions[:, 2] >= TH + params.next_view_min_height_m)  # all above the table
    distances = np.linalg.norm(positions - result.trace.frame.origin, axis=1)
    assert np.all(distances >= params.sensor_min_range_m - 1e-9)


def test_a_reply_without_a_ranked_list_is_its_own_only_answer(params):
    scene, cam = P.bottle_scene()
    points, T = render(scene, cam)
    from zgrasp.services.planner.registry import PLANNERS

    paper = PLANNERS["force_balance"](points, T, params, 0, 0)
    reply = to_reply(paper, PointCloud(points=points, T_world_sensor=T.tolist()))
    assert len(reply.grasps) == 1 and ranked_plans(reply)[0].T_world_tcp == reply.T_world_tcp
