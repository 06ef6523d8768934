"""serve() and request() under load and bad input: bounded workers, `busy`, checked selectors, honest
no-reply messages, subscribers that drop what they cannot use. Real Zenoh sessions on a loopback router."""

from __future__ import annotations

import logging
import threading

import pytest

from tests.common.inbox import wait_matching
from tests.security.conftest import wait_served
from zgrasp.common.messages import EpisodeEvent, ErrorReply, GroundTruthRequest, decode_error, encode
from zgrasp.common.transport import RemoteError, publisher, request, serve, subscribe


@pytest.fixture()
def KEY(key_prefix):
    return key_prefix + "/sim/ground_truth"


@pytest.fixture()
def PLAN_KEY(key_prefix):
    return key_prefix + "/planner/plan"


def error_of(replies) -> ErrorReply:
    reply = next(iter(replies))
    assert reply.ok is None
    return decode_error(reply.err.payload.to_bytes())


def test_nothing_serving_the_key_is_said_at_once_not_as_a_timeout(sessions, KEY):
    _, client = sessions
    with pytest.raises(RemoteError) as e:
        request(client, KEY, GroundTruthRequest(), GroundTruthRequest, timeout_s=60.0)
    assert e.value.code == "no_reply"
    assert "the sim is not running / returned nothing" in e.value.message and "within" not in e.value.message


def test_a_handler_that_never_answers_is_reported_as_the_wait_it_was(sessions, KEY):
    server, client = sessions
    release = threading.Event()
    queryable = serve(server, KEY, GroundTruthRequest, lambda req: release.wait() and req)
    try:
        wait_served(client, KEY)
        with pytest.raises(RemoteError) as e:
            request(client, KEY, GroundTruthRequest(), GroundTruthRequest, timeout_s=0.5)
        assert e.value.message.endswith("within 0.5 s")
    finally:
        release.set()
        queryable.undeclare()


def test_a_full_queryable_answers_busy_without_a_thread_per_query(sessions, KEY):
    server, client = sessions
    release = threading.Event()
    queryable = serve(server, KEY, GroundTruthRequest, lambda req: release.wait() and req, workers=1, backlog=1)
    threads_before = threading.active_count()
    try:
        wait_served(client, KEY)
        payload, attachment = encode(GroundTruthRequest())
        pending = [client.get(KEY, payload=payload, attachment=attachment, timeout=30.0) for _ in range(40)]
        # every query beyond the one running and the one waiting is answered `busy` while they block
        busy = [error_of(replies) for replies in pending[2:]]
        assert {e.code for e in busy} == {"busy"} and "retry later" in busy[0].message
        assert threading.active_count() <= threads_before + 1
        release.set()
        answered = [next(iter(replies)) for replies in pending[:2]]
        assert all(r.ok is not None for r in answered)
        assert request(client, KEY, GroundTruthRequest(), GroundTruthRequest, timeout_s=10.0) == GroundTruthRequest()
    finally:
        release.set()
        queryable.undeclare()


@pytest.mark.parametrize("parameters, problem", [
    ({"max_views": "-5"}, "max_views"), ({"alternative": "1000000000"}, "alternative"),
    ({"alternative": "1e9"}, "alternative"), ({"view_index": "3", "max_views": "2"}, "below max_views"),
    ({"planner": "../x"}, "planner"), ({"bogus": "1"}, "bogus"),
])
def test_planner_selector_parameters_are_checked_before_the_handler(sessions, PLAN_KEY, parameters, problem):
    server, client = sessions
    seen = []
    queryable = serve(server, PLAN_KEY, GroundTruthRequest, lambda req, q: seen.append(q) or req, with_parameters=True)
    try:
        wait_served(client, PLAN_KEY)
        with pytest.raises(RemoteError) as e:
            request(client, PLAN_KEY, GroundTruthRequest(), GroundTruthRequest, timeout_s=10.0, parameters=parameters)
        assert e.value.code == "bad_request" and problem in e.value.message and seen == []
        good = {"view_index": "1", "max_views": "2", "alternative": "3", "planner": "centroid"}
        request(client, PLAN_KEY, GroundTruthRequest(), GroundTruthRequest, timeout_s=10.0, parameters=good)
        assert seen == [good]
    finally:
        queryable.undeclare()


def test_a_failing_subscriber_callback_logs_one_line_and_keeps_receiving(sessions, key_prefix, caplog):
    server, client = sessions
    got_second = threading.Event()

    def on_event(ev: EpisodeEvent) -> None:
        if ev.phase == "first":
            raise KeyError("boom")
        got_second.set()

    sub = subscribe(server, key_prefix + "/executive/events", EpisodeEvent, on_event)
    put = publisher(client, key_prefix + "/executive/events")
    assert wait_matching(put.publisher, 10.0)
    with caplog.at_level(logging.WARNING, logger="zgrasp.transport"):
        put(EpisodeEvent(episode_id="e1", phase="first"))
        put(EpisodeEvent(episode_id="e1", phase="second"))
        assert got_second.wait(10.0)
    sub.undeclare()
    dropped = [r for r in caplog.records if "dropped message" in r.getMessage()]
    assert len(dropped) == 1 and "KeyError" in dropped[0].getMessage() and dropped[0].exc_info is None
