"""Issue 11: one loader of planner parameters, so a cloud planned offline and through the real
planner service (its own process, over Zenoh on loopback) gives the same plan."""

from __future__ import annotations

import os

import numpy as np

from zgrasp.common.keys import Keys
from zgrasp.common.messages import GraspPlan, NextView, NoGrasp, PointCloud
from zgrasp.common.transport import open_session, request
from zgrasp.services.planner.params import load_planner_params
from zgrasp.services.planner.registry import PLANNERS
from zgrasp.stack import Stack, free_loopback_endpoint

from . import shapes as P
from .conftest import render


def test_a_cloud_planned_offline_and_by_the_service_gives_the_same_plan():
    scene, cam = P.bottle_scene()
    points, T = render(scene, cam)
    params = load_planner_params()
    offline = PLANNERS[params.planner](points, T, params, 0, 0)
    robot = f"plan{os.getpid()}"
    with Stack(robot=robot, router=free_loopback_endpoint(), services=("planner",)).start() as stack:
        session = open_session(stack.router)
        try:
            reply = request(session, Keys(robot).planner_plan, PointCloud(points=points, T_world_sensor=T.tolist()),
                            (GraspPlan, NextView, NoGrasp), timeout_s=60.0)
        finally:
            session.close()
    assert isinstance(reply, GraspPlan), reply.reason
    assert offline.kind == "grasp", offline.reason
    np.testing.assert_allclose(reply.T_world_tcp, offline.grasp.T_world_tcp, atol=1e-9)
    assert len(reply.grasps) == len(offline.ranked_grasps) >= 5
    for served, planned in zip(reply.grasps, offline.ranked_grasps):
        np.testing.assert_allclose(served.T_world_tcp, planned.T_world_tcp, atol=1e-9)
        assert abs(served.score - planned.score) < 1e-12
