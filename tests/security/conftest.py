"""Fixtures of the security tests: a router on a free loopback port and sessions on it, and a whole
stack whose services share one runs directory."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest
import zenoh

from tests.common.inbox import wait_matching
from zgrasp.common.service_runtime import RUNS_DIR_ENV
from zgrasp.common.transport import open_session
from zgrasp.stack import Stack, free_loopback_endpoint


@pytest.fixture()
def sessions(router):
    """Two client sessions on the router: a server and a client."""
    server, client = open_session(router), open_session(router)
    yield server, client
    client.close()
    server.close()


def wait_served(session: zenoh.Session, key: str, timeout_s: float = 10.0) -> None:
    """Block until queries on ``key`` reach a queryable."""
    querier = session.declare_querier(key)
    try:
        if not wait_matching(querier, timeout_s):  # a querier has the same matching status as a publisher
            raise TimeoutError(f"nothing serves {key} after {timeout_s} s")
    finally:
        querier.undeclare()


@pytest.fixture()
def key_prefix(request) -> str:
    """A robot prefix of this test alone: queryables of earlier tests never answer its queries."""
    return "zgrasp/" + re.sub(r"[^A-Za-z0-9]+", "_", request.node.name)[-60:]


@pytest.fixture(scope="session")
def runs_root(tmp_path_factory) -> Path:
    """The runs directory every service of the security stack uses (``$ZGRASP_RUNS_DIR``)."""
    return tmp_path_factory.mktemp("sec") / "runs"


@pytest.fixture(scope="session")
def stack(runs_root, tmp_path_factory) -> Stack:
    """The whole stack as real processes on a free loopback port, its runs directory ``runs_root``."""
    s = Stack(robot=f"sec{os.getpid()}", router=free_loopback_endpoint(), log_dir=tmp_path_factory.mktemp("sec-logs"),
              log=sys.stdout, extra_env={RUNS_DIR_ENV: str(runs_root)})
    s.start(ready_timeout_s=240.0)
    yield s
    s.stop()


@pytest.fixture(scope="session")
def client(stack):
    session = open_session(stack.router)
    yield session
    session.close()
