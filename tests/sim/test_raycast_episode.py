"""A whole episode on a stack whose sim ray-casts its depth, and nothing rendered but the looks.

Real processes on a private loopback router; the sim reads ``depth_renderer = "raycast"`` from a
copy of the parameter files (``$ZGRASP_CONFIG_DIR``, ``params.config_copy_with_sim``), whatever the shipped default is.
"""

from __future__ import annotations

import os
import sys

import pytest

from zgrasp.common.config import CONFIG_ENV
from zgrasp.common.keys import Keys
from zgrasp.common.messages import DepthFrame, EpisodeRequest, EpisodeResult, FrameRequest
from zgrasp.common.transport import open_session, request
from zgrasp.services.sim.params import config_copy_with_sim
from zgrasp.stack import Stack, free_loopback_endpoint

READY_S = 240.0
EPISODE_S = 300.0


@pytest.fixture(scope="module")
def raycast_stack(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("raycast-stack")
    config = config_copy_with_sim(tmp / "config", depth_renderer="raycast")
    stack = Stack(robot=f"rc{os.getpid()}", router=free_loopback_endpoint(), log_dir=tmp / "logs", log=sys.stdout,
                  runs_dir=tmp / "runs", extra_env={CONFIG_ENV: str(config)})
    stack.start(READY_S)
    session = open_session(stack.router)
    yield stack, session, tmp / "runs"
    session.close()
    stack.stop()


def frame_count(session, robot: str) -> int:
    """The sim's frame number: one more than the frames it has rendered before this one."""
    return request(session, Keys(robot).sim("depth"), FrameRequest(), DepthFrame, timeout_s=30).seq


def test_episode_succeeds_with_raycast_depth_and_renders_only_to_look(raycast_stack):
    stack, session, runs = raycast_stack
    log = (stack.log_dir / f"{stack.robot}-sim.log").read_text()
    assert "depth renderer: raycast" in log
    before = frame_count(session, stack.robot)
    result = request(session, Keys(stack.robot).executive_run,
                     EpisodeRequest(object="box", seed=0, runs_dir=str(runs)), EpisodeResult, timeout_s=EPISODE_S)
    after = frame_count(session, stack.robot)
    assert result.success, (result.failure_phase, result.failure_reason)
    assert {"lift", "verdict"} <= set(result.phase_times_s)
    # one picture per view the planner was given, none while moving, closing, lifting or holding
    assert after - before - 1 == result.views_used >= 1
