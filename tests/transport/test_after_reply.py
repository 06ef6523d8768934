"""Work a queryable's handler defers past its reply (``transport.after_reply``), and the service
runtime's logging to the episode recording after a reply: over real Zenoh sessions on loopback."""

from __future__ import annotations

import argparse
import threading
import time

import pytest
import rerun as rr

from tests.common.inbox import wait_matching
from tests.common.test_recording import logged
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeEvent, FrameRequest
from zgrasp.common.recording import part_path
from zgrasp.common.service_runtime import ServiceRuntime
from zgrasp.common.transport import after_reply, declare_alive, open_session, publisher, request, serve, wait_alive, wait_gone

READY_S = 30.0   # generous bounds on event waits (a loaded machine), never a timing assertion
KEY = "zgrasp/afterreply"


@pytest.fixture(scope="module")
def sessions(router):
    server, client = open_session(router), open_session(router)
    yield server, client
    server.close()
    client.close()


def served(server, client, key: str, handler):
    """A queryable on ``key`` the client can reach (its liveliness token is seen after it)."""
    queryable = serve(server, key, FrameRequest, handler, name="after-reply-test")
    token = declare_alive(server, key + "/ready")
    assert wait_alive(client, [key + "/ready"], READY_S) == []
    return queryable, token


def test_deferred_work_runs_once_the_reply_has_gone(sessions):
    """The deferred work waits for the caller to have its reply: run before the reply it would wait in vain."""
    server, client = sessions
    reply_received, work_done = threading.Event(), threading.Event()
    saw_reply: list[bool] = []

    def deferred() -> None:
        saw_reply.append(reply_received.wait(READY_S))
        work_done.set()

    def handler(req: FrameRequest) -> FrameRequest:
        after_reply(deferred)
        return FrameRequest(seq=req.seq + 1)

    queryable, token = served(server, client, f"{KEY}/order", handler)
    try:
        assert request(client, f"{KEY}/order", FrameRequest(seq=4), FrameRequest, timeout_s=READY_S).seq == 5
        reply_received.set()
        assert work_done.wait(READY_S)
        assert saw_reply == [True]
    finally:
        token.undeclare()
        queryable.undeclare()


def test_deferred_work_that_fails_leaves_the_queryable_serving(sessions, caplog):
    server, client = sessions
    ran = []

    def handler(req: FrameRequest) -> FrameRequest:
        def deferred() -> None:
            ran.append(req.seq)
            raise RuntimeError("logging failed")
        after_reply(deferred)
        return req

    queryable, token = served(server, client, f"{KEY}/fails", handler)
    try:
        for seq in (1, 2, 3):
            assert request(client, f"{KEY}/fails", FrameRequest(seq=seq), FrameRequest, timeout_s=READY_S).seq == seq
    finally:
        token.undeclare()
        queryable.undeclare()
    # three queries on two workers: the one that answered the third had finished an earlier one's
    # deferred work (and logged its failure) before taking it
    assert set(ran) & {1, 2}
    assert "after-reply-test: work after the reply failed" in caplog.text


def test_outside_a_handler_deferred_work_runs_at_once():
    ran = []
    after_reply(lambda: ran.append("now"))
    assert ran == ["now"]


def wait_until(condition, timeout_s: float) -> bool:
    """Poll ``condition`` (state another thread changes, with no event to wait on) until true or timeout."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.001)
    return True


def test_a_log_after_the_reply_lands_in_the_part_even_when_the_episode_ends_first(router, tmp_path):
    """Work deferred before the log holds it back until the runtime has taken the executive's ``end``
    (its lease released): the part closes only after the pending log, so the entity is in it."""
    robot = "afterreply"
    args = argparse.Namespace(robot=robot, router=router, log_level="WARNING", zenoh_config=None, runs_dir=str(tmp_path))
    keys = Keys(robot)
    executive = open_session(router)
    with ServiceRuntime("planner", args) as rt:
        end_taken: list[bool] = []

        def until_the_episode_ended() -> None:
            end_taken.append(wait_until(lambda: rt.lease.held is None, READY_S))

        def handler(req: FrameRequest) -> FrameRequest:
            after_reply(until_the_episode_ended)  # deferred work runs in order: this first, then the log
            rt.log_after_reply(lambda rec: rec.log("/planner/after_reply", rr.TextLog("logged after the reply")))
            return req

        queryable, token = served(rt.session, executive, f"{KEY}/runtime", handler)
        events = publisher(executive, keys.executive_events)
        try:
            assert wait_matching(events.publisher, READY_S)
            events(EpisodeEvent(episode_id="ep", phase="begin", recording_id="rec-after", runs_subdir="after",
                                start_wall_s=time.time()))
            assert wait_alive(executive, [keys.recording("planner")], READY_S) == []
            assert request(executive, f"{KEY}/runtime", FrameRequest(seq=9), FrameRequest, timeout_s=READY_S).seq == 9
            events(EpisodeEvent(episode_id="ep", phase="end"))
            assert wait_gone(executive, [keys.recording("planner")], READY_S) == []
        finally:
            token.undeclare()
            queryable.undeclare()
            executive.close()
    assert end_taken == [True]
    assert "/planner/after_reply" in logged(part_path(tmp_path / "after" / "ep", "planner"))
