"""A private Zenoh router on a free loopback port, and a helper to run one ``grasp`` command."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from common.transport import ROUTER_ENV, open_router
from zgrasp.stack import free_loopback_endpoint

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def router():
    endpoint = free_loopback_endpoint()
    session = open_router(endpoint)
    yield endpoint
    session.close()


def run_grasp(args: list[str], router: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{ROUTER_ENV: router, "PYTHONPATH": str(REPO)})
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", *args], check=False, cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=timeout_s)
