"""Process environment for Vulkan rendering, set before sapien is imported."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

MESA_CACHE_ENV = "MESA_SHADER_CACHE_DIR"
STATE_DIR_ENV = "ZGRASP_STATE_DIR"


def default_mesa_cache(env: Mapping[str, str] = os.environ) -> Path:
    return Path(env.get(STATE_DIR_ENV) or Path.home() / ".cache" / "zgrasp").expanduser() / "mesa"


def mesa_cache(env: Mapping[str, str] = os.environ) -> Path:
    """Where a process with environment ``env`` keeps Mesa's shader and pipeline cache."""
    return Path(env[MESA_CACHE_ENV]) if env.get(MESA_CACHE_ENV) else default_mesa_cache(env)


def prepare_environment() -> None:
    """Point Mesa's shader cache at a persistent place (the first picture of a scene compiles pipelines)."""
    if not os.environ.get(MESA_CACHE_ENV):
        path = default_mesa_cache()
        try:
            path.mkdir(parents=True, exist_ok=True)
            os.environ[MESA_CACHE_ENV] = str(path)
        except OSError:
            pass  # an unwritable home: Mesa falls back to its own default


def pipeline_cache_note(env: Mapping[str, str] = os.environ) -> str:
    """What the sim's first picture will cost a process with environment ``env`` (a progress line)."""
    cache = mesa_cache(env)
    if cache.is_dir() and any(cache.iterdir()):
        return f"loading the render pipeline from the cache in {cache}"
    return "building render pipeline (first start on this machine, ~20 s)"


def configured_depth_renderer(env: Mapping[str, str] = os.environ) -> str:
    """The ``depth_renderer`` of ``config/sim.toml`` a sim started with environment ``env`` reads."""
    from zgrasp.common.config import CONFIG_ENV
    from zgrasp.services.sim.params import SIM_TOML, SimParams, load_sim_params

    toml = Path(env[CONFIG_ENV]) / "sim.toml" if env.get(CONFIG_ENV) else SIM_TOML
    return (load_sim_params(toml) if toml.exists() else SimParams()).depth_renderer


def sim_startup_note(env: Mapping[str, str] = os.environ) -> str:
    """The sim's progress line while a stack comes up: only SAPIEN's camera has a pipeline to build."""
    if configured_depth_renderer(env) == "raycast":
        return "ray-cast depth on the CPU (no render pipeline to build)"
    return pipeline_cache_note(env)
