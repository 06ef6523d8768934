"""Clouds the camera publishes are checked as they arrive: a query for a bad one gets a
``bad_cloud`` reply naming the problem, and the next good one is planned (a real planner process,
real Zenoh sessions on loopback)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from tests.common.inbox import wait_matching
from zgrasp.common.keys import Keys
from zgrasp.common.messages import GraspPlan, NextView, NoGrasp, PointCloud
from zgrasp.common.transport import RemoteError, open_session, publisher, request
from zgrasp.stack import Stack, free_loopback_endpoint

from . import shapes as P
from .conftest import render

MATCH_TIMEOUT_S = 30.0


def _publish(publish, points: np.ndarray, T: np.ndarray, seq: int) -> None:
    publish(PointCloud(points=points, T_world_sensor=T.tolist(), stamp=time.time(), seq=seq))


def _plan_by_seq(session, keys: Keys, seq: int):
    return request(session, keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=seq),
                   (GraspPlan, NextView, NoGrasp), timeout_s=60.0)


def test_a_bad_published_cloud_gets_bad_cloud_and_the_next_good_one_is_planned():
    scene, cam = P.bottle_scene()
    points, T = render(scene, cam)
    robot = f"pub{os.getpid()}"
    keys = Keys(robot)
    with Stack(robot=robot, router=free_loopback_endpoint(), services=("planner",)).start() as stack:
        session = open_session(stack.router)
        try:
            publish = publisher(session, keys.camera_cloud, bulky=True)
            assert wait_matching(publish.publisher, MATCH_TIMEOUT_S), "the planner never subscribed to the camera's clouds"
            _publish(publish, points * 1000.0, T, seq=5)   # millimetres
            with pytest.raises(RemoteError) as bad:
                _plan_by_seq(session, keys, 5)
            _publish(publish, points, T, seq=6)
            good = _plan_by_seq(session, keys, 6)
        finally:
            session.close()
        assert stack.dead() == []
    assert bad.value.code == "bad_cloud" and "millimetres" in bad.value.message and "cloud 5" in bad.value.message
    assert good.cloud_seq == 6 and isinstance(good, GraspPlan), getattr(good, "reason", good)
