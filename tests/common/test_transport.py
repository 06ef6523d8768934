"""common/transport.py over real Zenoh sessions: two clients of a router on a free loopback port."""

from __future__ import annotations

import json
import socket
import threading

import numpy as np
import pytest

from tests.common.inbox import Inbox, wait_matching
from zgrasp.common.messages import (
    ErrorReply,
    FrameRequest,
    GripperCommand,
    GripperResult,
    PointCloud,
    decode_error,
    encode,
)
from zgrasp.common.messages.codec import MAX_ATTACHMENT_BYTES, MAX_PAYLOAD_BYTES, encode_error
from zgrasp.common.transport import (
    Latest,
    RemoteError,
    alive_keys,
    declare_alive,
    open_session,
    publisher,
    refuses_connections,
    request,
    serve,
    session_config,
    wait_alive,
    wait_gone,
)
from zgrasp.stack import free_loopback_endpoint

KEY = "zgrasp/transporttest"
READY_S = 30.0          # generous bounds on event waits (a loaded CI machine), never a timing assertion


@pytest.fixture(scope="module")
def a(router):
    s = open_session(router)
    yield s
    s.close()


@pytest.fixture(scope="module")
def b(router):
    s = open_session(router)
    yield s
    s.close()


def served(server, client, key: str, handler, **kw):
    """Declare a queryable, then a liveliness token after it; once the client sees the token the
    router knows the queryable too (declarations from one session arrive in order)."""
    q = serve(server, key, kw.pop("model", GripperCommand), handler, **kw)
    token = declare_alive(server, key + "/ready")
    assert wait_alive(client, [key + "/ready"], READY_S) == []
    return q, token


def test_config_has_multicast_scouting_off_and_explicit_endpoints():
    conf = session_config("client", connect=["tcp/127.0.0.1:1"])
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:1"]
    assert json.loads(conf.get_json("listen/endpoints")) == []
    router = session_config("router", listen=["tcp/127.0.0.1:2"])
    assert json.loads(router.get_json("scouting/multicast/enabled")) is False
    assert json.loads(router.get_json("mode")) == "router"


def test_no_router_is_a_clear_error():
    with pytest.raises(RemoteError) as e:
        open_session(free_loopback_endpoint(), wait_for_router=False)
    assert e.value.code == "no_router" and "127.0.0.1" in e.value.message


def test_only_a_port_nothing_listens_on_refuses_connections(router):
    """A free port refuses (no router: say so without Zenoh's retry); a port something listens on,
    the router's included, does not, nor does an endpoint that is not TCP (left to Zenoh)."""
    free = free_loopback_endpoint()
    assert refuses_connections(free)
    with pytest.raises(RemoteError, match="connection refused") as e:
        open_session(free, wait_for_router=False)
    assert e.value.code == "no_router"
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        assert not refuses_connections(f"tcp/127.0.0.1:{listener.getsockname()[1]}")
        assert not refuses_connections(f"udp/127.0.0.1:{listener.getsockname()[1]}")
    assert not refuses_connections(router)
    open_session(router, wait_for_router=False).close()


def test_published_messages_arrive_whole_and_malformed_ones_are_dropped(a, b):
    key = f"{KEY}/cloud"
    inbox = Inbox(b, key, PointCloud)
    put = publisher(a, key, bulky=True)
    try:
        assert wait_matching(put.publisher, READY_S), "the subscriber never matched the publisher"
        pts = np.random.default_rng(0).normal(size=(48, 64, 3)).astype(np.float32)
        a.put(key, b"\x00junk", attachment=b"{not json")            # a malformed sample on the same key
        put(PointCloud(points=pts, stamp=3.5, seq=9))
        got = inbox.wait_for(lambda c: c.seq == 9, READY_S)
    finally:
        inbox.close()
    assert got is not None
    assert got.points.tobytes() == pts.tobytes() and got.stamp == 3.5
    assert all(isinstance(m, PointCloud) for m in inbox.messages)


def test_latest_waits_for_a_newer_message(a, b):
    key = f"{KEY}/latest"
    latest = Latest(b, key, FrameRequest)
    put = publisher(a, key)
    assert wait_matching(put.publisher, READY_S)
    assert latest.value is None and latest.count == 0
    put(FrameRequest(seq=1))
    assert latest.wait(READY_S).seq == 1
    seen = latest.count
    put(FrameRequest(seq=2))
    assert latest.wait(READY_S, after_count=seen).seq == 2 and latest.value.seq == 2


def test_requests_get_replies_and_every_failure_an_error_reply(a, b):
    key = f"{KEY}/gripper"

    def handler(cmd: GripperCommand) -> GripperResult:
        if cmd.action == "open":
            return GripperResult(ok=True, width_m=cmd.width_m or 0.085, object_detected=False)
        if cmd.force_n and cmd.force_n > 100:
            raise RemoteError("too_strong", f"{cmd.force_n} N")
        raise ZeroDivisionError("boom")

    q, token = served(a, b, key, handler, name="test")
    try:
        assert request(b, key, GripperCommand(action="open", width_m=0.04), GripperResult).width_m == 0.04
        with pytest.raises(RemoteError) as e:
            request(b, key, GripperCommand(action="close", force_n=500), GripperResult)
        assert (e.value.code, e.value.message) == ("too_strong", "500.0 N")
        with pytest.raises(RemoteError) as e:
            request(b, key, GripperCommand(action="close"), GripperResult)
        assert e.value.code == "internal" and "ZeroDivisionError: boom" in e.value.message
        with pytest.raises(RemoteError) as e:                       # the wrong message type
            request(b, key, FrameRequest(), GripperResult)
        assert e.value.code == "bad_request" and "zgrasp/GripperCommand" in e.value.message
        replies = list(b.get(key, payload=b"\x01\x02", timeout=READY_S))   # no header at all
        assert len(replies) == 1 and replies[0].ok is None
        assert json.loads(replies[0].err.payload.to_bytes())["code"] == "bad_request"
        with pytest.raises(RemoteError) as e:                       # a reply of another schema than asked for
            request(b, key, GripperCommand(action="open"), PointCloud)
        assert e.value.code == "bad_reply"
        # still serving after all of that
        assert request(b, key, GripperCommand(action="open"), GripperResult).width_m == 0.085
    finally:
        token.undeclare()
        q.undeclare()


def test_selector_parameters_reach_the_handler(a, b):
    key = f"{KEY}/params"
    seen: list[dict] = []

    def handler(cmd: GripperCommand, params: dict) -> GripperResult:
        seen.append(params)
        return GripperResult(ok=True, width_m=float(params["width"]), object_detected=False)

    q, token = served(a, b, key, handler, with_parameters=True)
    try:
        reply = request(b, key, GripperCommand(action="open"), GripperResult, parameters={"width": 0.03, "view": 1})
    finally:
        token.undeclare()
        q.undeclare()
    assert reply.width_m == 0.03 and seen == [{"width": "0.03", "view": "1"}]


def test_nobody_answering_is_no_reply(b):
    with pytest.raises(RemoteError) as e:
        request(b, f"{KEY}/nobody", GripperCommand(action="open"), GripperResult, timeout_s=0.5)
    assert e.value.code == "no_reply"


def test_a_long_handler_does_not_hold_up_other_queries(a, b):
    """The first query waits inside its handler until the second one has been handled: served one
    after the other on Zenoh's thread, the first would time out and the second never run."""
    key = f"{KEY}/concurrent"
    second_done = threading.Event()

    def handler(cmd: GripperCommand) -> GripperResult:
        if cmd.action == "close":
            assert second_done.wait(READY_S), "the second query was not handled while the first ran"
            return GripperResult(ok=True, width_m=0.0, object_detected=False)
        second_done.set()
        return GripperResult(ok=True, width_m=0.085, object_detected=False)

    q, token = served(a, b, key, handler)
    first: list = []
    t = threading.Thread(target=lambda: first.append(request(b, key, GripperCommand(action="close"), GripperResult,
                                                             timeout_s=READY_S)))
    try:
        t.start()
        assert request(b, key, GripperCommand(action="open"), GripperResult).width_m == 0.085
        t.join(READY_S)
    finally:
        token.undeclare()
        q.undeclare()
    assert first and first[0].width_m == 0.0


def test_liveliness_tokens_come_and_go(a, b):
    keys = [f"{KEY}/alive/one", f"{KEY}/alive/two"]
    tokens = [declare_alive(a, k) for k in keys]
    assert wait_alive(b, keys, READY_S) == []
    assert alive_keys(b, f"{KEY}/alive/*") == sorted(keys)
    tokens[0].undeclare()
    assert wait_gone(b, keys[:1], READY_S) == []
    assert alive_keys(b, f"{KEY}/alive/*") == keys[1:]
    assert wait_gone(b, keys[1:], 0.3) == keys[1:]                # still held: reported as present
    tokens[1].undeclare()
    assert wait_gone(b, keys[1:], READY_S) == []


def test_error_reply_payload_round_trips():
    err = ErrorReply(code="bad_cloud", message="all NaN")
    assert decode_error(encode_error(err)) == err
    assert decode_error(b"plain text from a foreign peer") == ErrorReply(code="error", message="plain text from a foreign peer")


def test_oversized_payloads_and_headers_are_refused_over_the_wire(a, b):
    """The codec's caps hold for what arrives from the network: a payload over MAX_PAYLOAD_BYTES (its
    array small, the rest trailing bytes) and a header over MAX_ATTACHMENT_BYTES (a huge string
    field) are refused with bad_request, and the handler never sees them."""
    key = f"{KEY}/caps"
    handled: list[PointCloud] = []

    def handler(cloud: PointCloud) -> GripperResult:
        handled.append(cloud)
        return GripperResult(ok=True, width_m=0.0, object_detected=False)

    q, token = served(a, b, key, handler, model=PointCloud)
    small = PointCloud(points=np.zeros((1, 3), np.float32))
    payload, attachment = encode(small)
    header = json.loads(attachment)
    header["fields"]["frame_id"] = "x" * (MAX_ATTACHMENT_BYTES + 1)
    try:
        for body, head, needle in ((payload + bytes(MAX_PAYLOAD_BYTES), attachment, "payload of"),
                                   (payload, json.dumps(header).encode(), "header of")):
            replies = list(b.get(key, payload=body, attachment=head, timeout=READY_S))
            assert len(replies) == 1 and replies[0].ok is None, needle
            err = json.loads(replies[0].err.payload.to_bytes())
            assert err["code"] == "bad_request" and needle in err["message"] and "over the cap" in err["message"], err
        assert request(b, key, small, GripperResult).ok                    # a small one still goes through
    finally:
        token.undeclare()
        q.undeclare()
    assert len(handled) == 1
