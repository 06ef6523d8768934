"""Issue 12: while a stack comes up it says, per service, what it is doing and when it is up."""

from __future__ import annotations

import io
import os

from zgrasp.services.sim.params import config_copy_with_sim
from zgrasp.services.sim.render_env import pipeline_cache_note
from zgrasp.stack import Stack, free_loopback_endpoint, startup_note

READY_S = 120.0


def test_each_service_gets_a_starting_line_then_an_up_line():
    log = io.StringIO()
    robot = f"progress{os.getpid()}"
    stack = Stack(robot=robot, router=free_loopback_endpoint(), services=("planner", "gripper"), log=log)
    try:
        stack.start(READY_S)
    finally:
        stack.stop()
    lines = [line for line in log.getvalue().splitlines() if line.startswith(f"[{robot}/stack] ")]
    for name in ("planner", "gripper"):
        starting = lines.index(f"[{robot}/stack] {name}: starting")
        up = [i for i, line in enumerate(lines) if line.startswith(f"[{robot}/stack] {name}: up after ")]
        assert len(up) == 1 and up[0] > starting, lines


def test_the_sim_line_says_whether_the_render_pipeline_must_be_built(tmp_path):
    env = {"ZGRASP_STATE_DIR": str(tmp_path)}
    assert pipeline_cache_note(env) == "building render pipeline (first start on this machine, ~20 s)"
    (tmp_path / "mesa" / "mesa_shader_cache_db").mkdir(parents=True)
    assert pipeline_cache_note(env) == f"loading the render pipeline from the cache in {tmp_path / 'mesa'}"
    other = tmp_path / "elsewhere"
    assert pipeline_cache_note({**env, "MESA_SHADER_CACHE_DIR": str(other)}).startswith("building")


def test_the_stack_line_for_the_sim_follows_its_depth_renderer(tmp_path):
    raycast = {"ZGRASP_STATE_DIR": str(tmp_path), "ZGRASP_CONFIG_DIR": str(config_copy_with_sim(
        tmp_path / "raycast", depth_renderer="raycast"))}
    sapien = {**raycast, "ZGRASP_CONFIG_DIR": str(config_copy_with_sim(tmp_path / "sapien", depth_renderer="sapien"))}
    assert startup_note("sim", raycast) == "ray-cast depth on the CPU (no render pipeline to build)"
    assert startup_note("sim", sapien) == pipeline_cache_note(sapien)
    assert startup_note("planner", sapien) == "starting"


def test_a_started_stack_used_as_a_context_starts_its_services_once():
    log = io.StringIO()
    robot = f"once{os.getpid()}"
    with Stack(robot=robot, router=free_loopback_endpoint(), services=("gripper",), log=log).start(READY_S) as stack:
        pid = stack.processes["gripper"].pid
    assert log.getvalue().count(f"[{robot}/stack] gripper: starting") == 1
    assert stack.processes["gripper"].pid == pid and stack.processes["gripper"].poll() is not None
