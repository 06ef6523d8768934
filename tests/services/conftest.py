"""A whole zgrasp stack as real processes on a free loopback port, shared by the service tests."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from zgrasp.common.geometry import make_transform
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeRequest, SceneInfo, SceneReset
from zgrasp.common.recording import EpisodeRecorder
from zgrasp.common.transport import open_session, request
from zgrasp.services.executive.episode import Episode, EpisodeContext
from zgrasp.services.executive.params import ExecutiveParams
from zgrasp.stack import Stack, free_loopback_endpoint

BOX_RESET_TIMEOUT_S = 120.0


@pytest.fixture(scope="session")
def stack(tmp_path_factory) -> Stack:
    logs = tmp_path_factory.mktemp("stack-logs")
    s = Stack(robot=f"ci{os.getpid()}", router=free_loopback_endpoint(), log_dir=logs, log=sys.stdout,
              runs_dir=tmp_path_factory.getbasetemp())
    s.start(ready_timeout_s=240.0)
    yield s
    s.stop()


@pytest.fixture(scope="session")
def client(stack):
    session = open_session(stack.router)
    yield session
    session.close()


@pytest.fixture()
def runs_dir(tmp_path) -> Path:
    return tmp_path / "runs"


@pytest.fixture()
def box_episode(stack, client, tmp_path):
    """An executive episode on the real stack with the library's box (50 x 70 x 120 mm) standing at
    x = 0.5 m: (episode, keys, T_world_box), for tests that drive the episode's steps one by one."""
    keys = Keys(stack.robot)
    standing = make_transform(np.eye(3), np.array([0.5, 0.0, 0.0])).tolist()
    info = request(client, keys.sim("reset"), SceneReset(object="box", pose=standing), SceneInfo,
                   timeout_s=BOX_RESET_TIMEOUT_S)
    ep = Episode(EpisodeContext(client, keys, ExecutiveParams(), EpisodeRecorder("executive")),
                 EpisodeRequest(object="box", runs_dir=str(tmp_path)))
    return ep, keys, np.asarray(info.T_world_object)
