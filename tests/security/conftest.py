"""Fixtures of the security tests: a router on a free loopback port and sessions on it."""

from __future__ import annotations

import re
import threading

import pytest
import zenoh

from common.transport import open_router, open_session
from zgrasp.stack import free_loopback_endpoint


@pytest.fixture(scope="module")
def router():
    endpoint = free_loopback_endpoint()
    hub = open_router(endpoint)
    yield endpoint
    hub.close()


@pytest.fixture()
def sessions(router):
    """Two client sessions on the router: a server and a client."""
    server, client = open_session(router), open_session(router)
    yield server, client
    client.close()
    server.close()


def wait_matched(entity, timeout_s: float = 10.0) -> None:
    """Block until the router routes what ``entity`` (a Zenoh publisher or querier) sends to someone."""
    matched = threading.Event()
    listener = entity.declare_matching_listener(lambda status: status.matching and matched.set())
    try:
        if not (entity.matching_status.matching or matched.wait(timeout_s)):
            raise TimeoutError(f"nothing matches {entity.key_expr} after {timeout_s} s")
    finally:
        listener.undeclare()


def wait_served(session: zenoh.Session, key: str, timeout_s: float = 10.0) -> None:
    """Block until queries on ``key`` reach a queryable."""
    querier = session.declare_querier(key)
    try:
        wait_matched(querier, timeout_s)
    finally:
        querier.undeclare()


@pytest.fixture()
def key_prefix(request) -> str:
    """A robot prefix of this test alone: queryables of earlier tests never answer its queries."""
    return "zgrasp/" + re.sub(r"[^A-Za-z0-9]+", "_", request.node.name)[-60:]
