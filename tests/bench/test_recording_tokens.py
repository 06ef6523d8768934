"""The executive's wait for the services' recording tokens (twice an episode) follows liveliness
changes through a subscriber: real sessions on a real router, tokens declared by another session."""

from __future__ import annotations

import pytest

from zgrasp.common.keys import Keys
from zgrasp.common.transport import declare_alive, open_router, open_session
from zgrasp.services.executive.episode import TokenWatch
from zgrasp.stack import free_loopback_endpoint

WAIT_S = 20.0  # an upper bound only: each wait below ends on the token change it waits for


@pytest.fixture()
def sessions():
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    executive, service = open_session(endpoint), open_session(endpoint)
    yield executive, service
    for s in (service, executive, router):
        s.close()


def test_waits_end_when_tokens_appear_and_go(sessions):
    executive, service = sessions
    keys = Keys("tokenwatch")
    early = declare_alive(service, keys.recording("sim"))  # declared before the watch: seen through history
    watch = TokenWatch(executive, keys.recording("*"))
    wanted = [keys.recording("sim"), keys.recording("camera")]
    late = declare_alive(service, keys.recording("camera"))
    assert watch.wait(wanted, True, WAIT_S) == []
    early.undeclare()
    late.undeclare()
    assert watch.wait(wanted, False, WAIT_S) == []


def test_a_token_that_never_comes_is_reported_after_the_timeout(sessions):
    executive, service = sessions
    keys = Keys("tokenwatch2")
    token = declare_alive(service, keys.recording("arm"))
    watch = TokenWatch(executive, keys.recording("*"))
    assert watch.wait([keys.recording("arm"), keys.recording("planner")], True, 0.3) == [keys.recording("planner")]
    assert watch.wait([keys.recording("arm")], False, 0.3) == [keys.recording("arm")]
    token.undeclare()
