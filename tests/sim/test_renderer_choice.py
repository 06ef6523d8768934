"""Choosing the sim's depth renderer: the parameter, its errors, and the start-up line it gives."""

from __future__ import annotations

import pytest

from zgrasp.common.config import CONFIG_DIR, CONFIG_ENV, ConfigError
from zgrasp.services.sim.params import SimParams, config_copy_with_sim, load_sim_params
from zgrasp.services.sim.render_env import sim_startup_note


def test_depth_renderer_is_one_of_two_names():
    assert load_sim_params(overrides=["depth_renderer=sapien"]).depth_renderer == "sapien"
    assert load_sim_params(overrides=["depth_renderer=raycast"]).depth_renderer == "raycast"
    with pytest.raises(ConfigError, match="depth_renderer"):
        load_sim_params(overrides=["depth_renderer=opengl"])


def test_config_copy_sets_the_sim_value_and_keeps_the_rest(tmp_path):
    folder = config_copy_with_sim(tmp_path / "config", depth_renderer="sapien", camera_width_px=320)
    copied = load_sim_params(folder / "sim.toml")
    assert (copied.depth_renderer, copied.camera_width_px) == ("sapien", 320)
    assert copied.camera_height_px == load_sim_params().camera_height_px
    assert (folder / "robot.toml").read_text() == (CONFIG_DIR / "robot.toml").read_text()
    with pytest.raises(ValueError):
        config_copy_with_sim(tmp_path / "bad", depth_renderer="opengl")


def test_startup_line_names_the_pipeline_only_for_sapien(tmp_path):
    state = {"ZGRASP_STATE_DIR": str(tmp_path / "state")}
    raycast = config_copy_with_sim(tmp_path / "raycast", depth_renderer="raycast")
    sapien = config_copy_with_sim(tmp_path / "sapien", depth_renderer="sapien")
    assert sim_startup_note({**state, CONFIG_ENV: str(raycast)}) == "ray-cast depth on the CPU (no render pipeline to build)"
    assert sim_startup_note({**state, CONFIG_ENV: str(sapien)}).startswith("building render pipeline")


def test_a_world_without_rendering_refuses_depth_whatever_the_renderer():
    from zgrasp.services.sim.errors import SimError
    from zgrasp.services.sim.world import SimWorld

    world = SimWorld(SimParams(depth_renderer="raycast"), render=False)
    with pytest.raises(SimError, match="without rendering"):
        world.capture()
