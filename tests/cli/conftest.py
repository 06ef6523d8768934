"""The ``grasp`` console script as a user runs it: a subprocess in an empty working directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

GRASP = str(Path(sys.executable).parent / "grasp")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture()
def grasp(tmp_path):
    """Run ``grasp ARGS`` in an empty directory; ``env`` entries are added to the environment."""

    def run(*args: str, env: dict[str, str] | None = None, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
        full_env = {k: v for k, v in os.environ.items() if k != "ZGRASP_ROUTER"} | (env or {})
        return subprocess.run([GRASP, *args], cwd=tmp_path, env=full_env, capture_output=True, text=True,
                              timeout=timeout_s)

    run.cwd = tmp_path
    return run
