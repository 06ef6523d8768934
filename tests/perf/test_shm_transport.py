"""Issue 12: clouds in Zenoh shared memory on one host, over the network otherwise, chosen by Zenoh.

Two real planner processes on one router: one whose session sees this host's shared memory, one
whose Zenoh config turns it off (another "host" as far as shared memory goes). The same 640x480
cloud published to each gives byte-identical clouds and identical plans; raw subscribers in this
process show which path each side took.
"""

from __future__ import annotations

import os
import threading
import zlib
from pathlib import Path

import numpy as np
import pytest
import zenoh

from tests.common.inbox import wait_matching
from zgrasp.common.keys import Keys
from zgrasp.common.messages import GraspPlan, NextView, NoGrasp, PointCloud, encode, wire_copy
from zgrasp.common.shm import is_shared
from zgrasp.common.transport import open_session, publisher, request
from zgrasp.services.planner.sample import sample_cloud
from zgrasp.stack import Stack, free_loopback_endpoint

READY_S = 120.0   # generous bounds on event waits (a loaded machine), never a timing assertion
PLAN_TIMEOUT_S = 120.0
NO_SHM = "{transport: {shared_memory: {enabled: false}}}"


@pytest.fixture(scope="module")
def no_shm_config(tmp_path_factory) -> str:
    path = Path(tmp_path_factory.mktemp("zenoh")) / "no-shm.json5"
    path.write_text(NO_SHM)
    return str(path)


@pytest.fixture(scope="module")
def planners(no_shm_config):
    """(router, robot with shared memory, robot without): one planner process each."""
    tag = os.getpid()
    shm_robot, net_robot = f"shm{tag}", f"net{tag}"
    shm = Stack(robot=shm_robot, router=free_loopback_endpoint(), services=("planner",)).start(READY_S)
    net = Stack(robot=net_robot, router=shm.router, start_router=False, services=("planner",),
                zenoh_config=no_shm_config)
    try:
        net.start(READY_S)
        yield shm.router, shm_robot, net_robot
    finally:
        net.stop()
        shm.stop()


class RawInbox:
    """The raw samples (payload bytes, and whether they came in shared memory) on one key."""

    def __init__(self, session: zenoh.Session, key: str):
        self._cond = threading.Condition()
        self.samples: list[tuple[bytes, bool]] = []
        self._sub = session.declare_subscriber(key, self._add)

    def _add(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.samples.append((sample.payload.to_bytes(), is_shared(sample.payload)))
            self._cond.notify_all()

    def wait(self, count: int, timeout_s: float) -> list[tuple[bytes, bool]]:
        with self._cond:
            self._cond.wait_for(lambda: len(self.samples) >= count, timeout=timeout_s)
            return list(self.samples)


def _session(router: str, config: str | None = None) -> zenoh.Session:
    return open_session(router, config_file=config)


@pytest.mark.parametrize("as_the_camera_makes_it", [False, True], ids=["plain array", "wire array"])
def test_shared_memory_and_network_paths_give_byte_identical_clouds_and_identical_plans(planners, no_shm_config,
                                                                                    as_the_camera_makes_it):
    """Both for a plain array (copied into bytes when encoded) and for a wire array (the camera's
    clouds: sent from its own memory)."""
    router, shm_robot, net_robot = planners
    points, T = sample_cloud(seed=0)
    if as_the_camera_makes_it:
        points = wire_copy(points)
    seq = 8 if as_the_camera_makes_it else 7
    cloud = PointCloud(points=points, T_world_sensor=T.tolist(), stamp=1.0, seq=seq)
    sent_bytes = points.tobytes()
    camera, local, remote = _session(router), _session(router), _session(router, no_shm_config)
    try:
        replies, seen = {}, {}
        for robot in (shm_robot, net_robot):
            key = Keys(robot).camera_cloud
            seen[robot] = (RawInbox(local, key), RawInbox(remote, key))
            publish = publisher(camera, key, bulky=True)
            assert wait_matching(publish.publisher, READY_S), f"no subscriber matched {key}"
            publish(cloud)
            replies[robot] = request(camera, Keys(robot).planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=seq),
                                     (GraspPlan, NextView, NoGrasp), timeout_s=PLAN_TIMEOUT_S)
        for robot in (shm_robot, net_robot):
            (on_host,), (off_host,) = seen[robot][0].wait(1, READY_S), seen[robot][1].wait(1, READY_S)
            assert on_host[1] and not off_host[1], "shared memory on this host, the network for the other"
            assert on_host[0] == off_host[0] == encode(cloud)[0]
        shm_plan, net_plan = replies[shm_robot], replies[net_robot]
        assert shm_plan.cloud_crc32 == net_plan.cloud_crc32 == zlib.crc32(sent_bytes)
        assert type(shm_plan) is type(net_plan)
        assert shm_plan.model_dump(exclude={"timing_ms", *shm_plan.ARRAYS}) == net_plan.model_dump(
            exclude={"timing_ms", *net_plan.ARRAYS})
        for name in shm_plan.ARRAYS:        # a plan's obstacles, bit for bit
            assert getattr(shm_plan, name).tobytes() == getattr(net_plan, name).tobytes()
    finally:
        for s in (camera, local, remote):
            s.close()
