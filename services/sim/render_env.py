"""Process environment for Vulkan rendering, set before sapien is imported."""

from __future__ import annotations

import os
from pathlib import Path

MESA_CACHE_ENV = "MESA_SHADER_CACHE_DIR"


def default_mesa_cache() -> Path:
    return Path(os.environ.get("ZGRASP_STATE_DIR", Path.home() / ".cache" / "zgrasp")).expanduser() / "mesa"


def prepare_environment() -> None:
    """Point Mesa's shader cache at a persistent place (the first picture of a scene compiles pipelines)."""
    if not os.environ.get(MESA_CACHE_ENV):
        path = default_mesa_cache()
        try:
            path.mkdir(parents=True, exist_ok=True)
            os.environ[MESA_CACHE_ENV] = str(path)
        except OSError:
            pass  # an unwritable home: Mesa falls back to its own default
