"""A whole zgrasp stack as real processes on a free loopback port, shared by the service tests."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from zgrasp.common.transport import open_session
from zgrasp.stack import Stack, free_loopback_endpoint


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
