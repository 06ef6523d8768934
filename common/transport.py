"""Zenoh sessions and the few patterns every service uses: publish, serve a queryable, request.

Every session has multicast scouting off and names its endpoints explicitly (loopback by
default). Services run as clients of one router (``grasp serve router`` or ``grasp up``).
"""

from __future__ import annotations

import ipaddress
import json
import logging
import os
import queue
import re
import socket
import threading
import time
from pathlib import Path
from typing import Callable, TypeVar

import zenoh
from pydantic import ValidationError
from pydantic_core import from_json

from zgrasp.common.config import ConfigError
from zgrasp.common.messages.codec import (
    ErrorReply,
    Message,
    MessageError,
    decode,
    decode_any,
    decode_error,
    encode,
    encode_error,
)
from zgrasp.common.messages.lease import (
    NO_CREDENTIAL,
    Credential,
    LeaseGuard,
    acting_under,
    publication_credential,
    read_credential,
    request_credential,
)
from zgrasp.common.messages.selectors import SELECTORS
from zgrasp.common.shm import shared_payload

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
ROUTER_ENV = "ZGRASP_ROUTER"
ZENOH_CONFIG_ENV = "ZGRASP_ZENOH_CONFIG"  # a Zenoh config file (JSON5) merged under zgrasp's defaults
log = logging.getLogger("zgrasp.transport")
SERVE_WORKERS = 2   # handler threads per queryable
SERVE_BACKLOG = 2   # queries waiting for a handler before the queryable answers `busy`
NO_REPLY_AT_ONCE = 0.5  # a query that ends this fraction of its timeout early was not waited for
ZENOH_TIMEOUT = ("error", "Timeout")  # the error reply Zenoh itself gives when a queryable never answered

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)


class RemoteError(RuntimeError):
    """A queryable answered with an error reply, or nobody answered."""

    def __init__(self, code: str, message: str):
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message


def router_endpoint() -> str:
    return os.environ.get(ROUTER_ENV, DEFAULT_ROUTER)


ENDPOINT_FORM = "tcp/HOST:PORT (e.g. tcp/127.0.0.1:7447)"
_ENDPOINT = re.compile(r"(?P<protocol>tcp|udp|tls|quic|ws)/(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+)"
                       r":(?P<port>\d{1,5})(?:[?#].*)?")
TCP_PROTOCOLS = ("tcp", "tls")


def check_endpoint(endpoint: str) -> str:
    """``endpoint`` unchanged if it is a Zenoh locator ``PROTOCOL/HOST:PORT``, else a ConfigError that
    shows the expected form (Zenoh's own error is a multi-line JSON5 parse message)."""
    match = _ENDPOINT.fullmatch(endpoint)
    if match is None or int(match["port"]) > 65535:
        raise ConfigError(f"bad Zenoh endpoint {endpoint!r}: expected {ENDPOINT_FORM}")
    return endpoint


NO_ROUTER_WAIT_S = 2.0      # how long a client that does not wait for the router retries before "no router"
CONNECT_RETRY_MS = 100      # ... and how often


def session_config(mode: str = "client", connect: list[str] | None = None, listen: list[str] | None = None,
                   wait_for_router: bool = True, config_file: str | None = None) -> zenoh.Config:
    """A Zenoh config: the file ``config_file`` (or ``$ZGRASP_ZENOH_CONFIG``; TLS, access control, any
    Zenoh key) under zgrasp's own keys — the mode and endpoints given here always, multicast scouting
    off unless the file has a ``scouting`` section. Raises ConfigError (one line) for a file Zenoh
    cannot read, or a ``tls/`` endpoint the file gives no certificates for."""
    for endpoint in (connect or []) + (listen or []):
        check_endpoint(endpoint)
    path = config_file or os.environ.get(ZENOH_CONFIG_ENV) or None
    conf = _zenoh_file(path) if path else zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    if not (path and "scouting" in _top_level_keys(Path(path).read_text())):
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    conf.insert_json5("listen/endpoints", json.dumps(listen or []))
    conf.insert_json5("connect/endpoints", json.dumps(connect or []))
    if mode == "client" and wait_for_router:
        conf.insert_json5("connect/timeout_ms", "-1")  # wait for the router instead of failing at once
    elif mode == "client":
        # retry briefly: a router that has just restarted refuses a first connection now and then, and
        # "no stack running" (a second stack started on its port) would be the wrong answer
        conf.insert_json5("connect/timeout_ms", str(int(NO_ROUTER_WAIT_S * 1000)))
        conf.insert_json5("connect/retry", json.dumps({"period_init_ms": CONNECT_RETRY_MS,
                                                       "period_max_ms": CONNECT_RETRY_MS, "period_increase_factor": 1.0}))
    _check_tls(conf, (listen or []) if mode == "router" else (connect or []), mode, path)
    return conf


def open_session(router: str | None = None, wait_for_router: bool = True, config_file: str | None = None) -> zenoh.Session:
    """A client session connected to the router (``$ZGRASP_ROUTER`` or loopback 7447).

    With ``wait_for_router=False`` it raises :class:`RemoteError` when no router answers within
    ``NO_ROUTER_WAIT_S``.
    After a router restart the session reconnects by itself and re-declares what it had declared.
    """
    endpoint = router or router_endpoint()
    conf = session_config("client", connect=[endpoint], wait_for_router=wait_for_router, config_file=config_file)
    if not wait_for_router and refuses_connections(endpoint):
        raise RemoteError("no_router", f"no Zenoh router at {endpoint}: connection refused")
    try:
        return zenoh.open(conf)
    except zenoh.ZError as e:
        raise RemoteError("no_router", f"no Zenoh router at {endpoint}: {_first_line(e)}") from e


def refuses_connections(endpoint: str) -> bool:
    """Whether nothing listens on a TCP-based endpoint (``tcp/``, ``tls/``) now: its host refuses
    the connection. Then there is no router to retry for (Zenoh's retry would spend
    ``NO_ROUTER_WAIT_S``, on every ``grasp run`` or bench that starts its own stack); any other
    answer (a listener, a timeout, another protocol) is left to Zenoh."""
    match = _ENDPOINT.fullmatch(endpoint)
    if match is None or match["protocol"] not in TCP_PROTOCOLS:
        return False
    try:
        socket.create_connection((match["host"].strip("[]"), int(match["port"])), timeout=NO_ROUTER_WAIT_S).close()
    except ConnectionRefusedError:
        return True
    except OSError:
        pass
    return False


def open_router(listen: str | None = None, config_file: str | None = None,
                connect: list[str] | None = None) -> zenoh.Session:
    """A router-mode session: the hub every service connects to. ``connect`` names other routers to
    join (another host's listening endpoint): Zenoh keeps retrying one that is not up yet and routes
    between them, so a client of either reaches the services of both. Warns (one line) when it
    listens on a non-loopback address without TLS; raises ConfigError when it cannot listen."""
    endpoint = listen or router_endpoint()
    conf = session_config("router", connect=connect, listen=[endpoint], config_file=config_file)
    warning = insecure_listen_warning(endpoint)
    if warning:
        log.warning(warning)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as e:
        raise ConfigError(f"cannot listen on {endpoint}: {_first_line(e)}") from e


def insecure_listen_warning(endpoint: str) -> str | None:
    """The loud one-line warning for listening on a non-loopback address without TLS, else None."""
    if _is_tls(endpoint) or _is_loopback(endpoint):
        return None
    return (f"WARNING: listening on {endpoint} without TLS: anyone who can reach this address can command the "
            "robot (secure profile: README 'Secure multi-host')")


# A JSON5 token: a string, a comment, punctuation, or a bare word (key, number, literal).
_JSON5_TOKEN = re.compile(r'"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])*\'|//[^\n]*|/\*[\s\S]*?\*/|[{}\[\]:,]|[^\s{}\[\]:,"\'/]+')


def _top_level_keys(text: str) -> set[str]:
    """The keys of the outermost object of a JSON5 text (Zenoh cannot say which keys a file set)."""
    keys, depth, previous = set(), 0, ""
    for token in (m.group() for m in _JSON5_TOKEN.finditer(text)):
        if token.startswith(("//", "/*")):
            continue
        if token in "{[":
            depth += 1
        elif token in "}]":
            depth -= 1
        elif token == ":" and depth == 1:
            keys.add(previous.strip("\"'"))
        previous = token
    return keys


def _zenoh_file(path: str) -> zenoh.Config:
    if not Path(path).is_file():
        raise ConfigError(f"Zenoh config file not found: {path}")
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as e:
        raise ConfigError(f"Zenoh config {path} is not valid: {_first_line(e)}") from e


def _check_tls(conf: zenoh.Config, endpoints: list[str], mode: str, path: str | None) -> None:
    """A ``tls/`` endpoint needs certificates in the config file: say which, in one line."""
    if not any(_is_tls(e) for e in endpoints):
        return
    needed = ("root_ca_certificate",) + (("listen_certificate", "listen_private_key") if mode == "router" else ())
    tls = json.loads(conf.get_json("transport/link/tls"))
    missing = [k for k in needed if not tls.get(k)]
    if missing:
        raise ConfigError(f"{endpoints[0]} needs TLS certificates: transport/link/tls/{', '.join(missing)} missing "
                          f"from {path or 'the Zenoh config'} (make them with `grasp certs`, then "
                          f"--zenoh-config certs/<name>.json5 or ${ZENOH_CONFIG_ENV})")


def _is_tls(endpoint: str) -> bool:
    return endpoint.startswith(("tls/", "quic/"))


def _is_loopback(endpoint: str) -> bool:
    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _first_line(error: Exception) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def publisher(session: zenoh.Session, key: str, bulky: bool = False) -> Callable[[Message], None]:
    """A function that publishes a message on ``key``; bulky data (clouds) blocks instead of dropping.

    A bulky payload goes in shared memory to subscribers on this host (``common/shm.py``), over the
    network to the others. The executive's ``begin``/``end`` events carry its episode lease
    (``common/messages/lease.py``)."""
    cc = zenoh.CongestionControl.BLOCK if bulky else zenoh.CongestionControl.DROP
    pub = session.declare_publisher(key, congestion_control=cc)

    def put(msg: Message) -> None:
        payload, attachment = encode(msg, publication_credential(msg))
        pub.put(shared_payload(payload), attachment=attachment)

    put.publisher = pub  # keep it alive with the function
    return put


def subscribe(session: zenoh.Session, key: str, model: type[M], on_message: Callable[..., None],
              with_credential: bool = False) -> zenoh.Subscriber:
    """Call ``on_message`` with each decoded message (and its lease :class:`Credential` with
    ``with_credential``); a malformed message, or one the callback fails on, is logged in one line
    and dropped."""

    def handler(sample: zenoh.Sample) -> None:
        attachment = _bytes(sample.attachment)
        try:
            msg = decode(_bytes(sample.payload), attachment, model)
        except MessageError as e:
            log.warning("dropped malformed message on %s: %s", key, e)
            return
        try:
            on_message(msg, _credential(attachment)) if with_credential else on_message(msg)
        except Exception as e:  # one bad message must not spill tracebacks or stop the subscriber
            log.warning("dropped message on %s: %s: %s", key, type(e).__name__, e)

    return session.declare_subscriber(key, handler)


class Latest:
    """Keeps the newest message seen on a key; ``wait`` blocks until one newer than a stamp arrives."""

    def __init__(self, session: zenoh.Session, key: str, model: type[M]):
        self._cond = threading.Condition()
        self._msg: M | None = None
        self._count = 0
        self._sub = subscribe(session, key, model, self._store)

    def _store(self, msg: Message) -> None:
        with self._cond:
            self._msg, self._count = msg, self._count + 1
            self._cond.notify_all()

    @property
    def value(self):
        with self._cond:
            return self._msg

    def wait(self, timeout_s: float, after_count: int = 0):
        with self._cond:
            self._cond.wait_for(lambda: self._count > after_count, timeout=timeout_s)
            return self._msg if self._count > after_count else None

    @property
    def count(self) -> int:
        with self._cond:
            return self._count


_guards: dict[int, LeaseGuard] = {}


def guard_session(session: zenoh.Session, guard: LeaseGuard) -> None:
    """Make every queryable served on ``session`` refuse robot commands outside the held lease."""
    _guards[id(session)] = guard


def unguard_session(session: zenoh.Session) -> None:
    _guards.pop(id(session), None)


_deferred = threading.local()  # per handler thread: what its handler asked to run after the reply


def after_reply(fn: Callable[[], None]) -> None:
    """Run ``fn`` on this thread once the reply to the query it is answering has gone (at once outside
    a queryable's handler): work the caller need not wait for, such as logging to a recording."""
    jobs = getattr(_deferred, "jobs", None)
    if jobs is None:
        fn()
    else:
        jobs.append(fn)


def _run_deferred(label: str) -> None:
    jobs, _deferred.jobs = _deferred.jobs or [], None
    for fn in jobs:
        try:
            fn()
        except Exception:  # the reply has gone: the failure is logged, the worker serves on
            log.exception("%s: work after the reply failed", label)


class _Workers:
    """A fixed set of daemon threads and a bounded backlog for one queryable (no thread per query)."""

    def __init__(self, name: str, workers: int, backlog: int):
        self._slots = threading.BoundedSemaphore(workers + backlog)
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        for i in range(workers):
            threading.Thread(target=self._run, name=f"serve:{name}:{i}", daemon=True).start()

    def submit(self, fn: Callable[[zenoh.Query], None], query: zenoh.Query) -> bool:
        """Queue ``fn(query)``; False, with nothing queued, when every worker and backlog slot is taken."""
        if not self._slots.acquire(blocking=False):
            return False
        self._jobs.put((fn, query))
        return True

    def _run(self) -> None:
        while True:
            fn, query = self._jobs.get()
            try:
                fn(query)
            finally:
                self._slots.release()


def serve(
    session: zenoh.Session,
    key: str,
    request_model: type[M],
    handler: Callable[..., Message],
    name: str = "",
    with_parameters: bool = False,
    workers: int = SERVE_WORKERS,
    backlog: int = SERVE_BACKLOG,
) -> zenoh.Queryable:
    """Answer queries on ``key``: decode, call ``handler``, reply; any failure gets an error reply.

    With ``with_parameters`` the handler also gets the selector's parameters as a dict
    (``key?view_index=1;planner=centroid``), checked first against the key's model in
    ``common/messages/selectors.py``. ``workers`` threads run the handler; ``backlog`` more queries
    wait, and any beyond get a ``busy`` reply at once. On a session under a :class:`LeaseGuard`,
    robot commands from outside the episode's lease get ``lease_held``; the handler's own requests
    carry the lease of the query it answers. What the handler hands to :func:`after_reply` runs once
    the reply has gone. A malformed request or an exception in the handler never takes the service
    down.
    """
    label = name or key
    pool = _Workers(label, workers, backlog)

    def on_query(query: zenoh.Query) -> None:
        # Handle off Zenoh's receive thread: a long handler (an episode, a trajectory) must not
        # hold up delivery of other messages on this session.
        if not pool.submit(answer, query):
            _reply_error(query, "busy", f"{label} is busy ({workers} requests running, {backlog} waiting): retry later")
            query.drop()

    def answer(query: zenoh.Query) -> None:
        _deferred.jobs = []
        try:
            _answer(query)
        except Exception as e:  # a reply that cannot be sent: the caller sees no reply, we keep serving
            log.warning("%s: could not reply: %s: %s", label, type(e).__name__, e)
        finally:
            query.drop()  # the final reply now, not when the garbage collector gets to it
            _run_deferred(label)

    def _answer(query: zenoh.Query) -> None:
        attachment = _bytes(query.attachment)
        try:
            request = decode(_bytes(query.payload), attachment, request_model)
            parameters = _checked_parameters(key, query) if with_parameters else {}
        except MessageError as e:
            _reply_error(query, "bad_request", str(e))
            return
        credential = _credential(attachment)
        guard = _guards.get(id(session))
        refusal = guard.refusal(_relative_key(key), credential) if guard else None
        if refusal:
            _reply_error(query, "lease_held", refusal)
            return
        with acting_under(credential.key or None):
            reply = _handle(request, parameters)
        if isinstance(reply, ErrorReply):
            query.reply_err(encode_error(reply))
        else:
            payload, reply_attachment = encode(reply)
            query.reply(query.key_expr, shared_payload(payload), attachment=reply_attachment,  # depth frames
                        express=True)

    def _handle(request: Message, parameters: dict[str, str]) -> Message:
        try:
            return handler(request, parameters) if with_parameters else handler(request)
        except RemoteError as e:
            return ErrorReply(code=e.code, message=e.message)
        except Exception as e:  # the reply names the problem; the service keeps serving
            log.exception("%s handler failed", label)
            return ErrorReply(code="internal", message=f"{type(e).__name__}: {e}")

    return session.declare_queryable(key, on_query)


def request(
    session: zenoh.Session,
    key: str,
    msg: Message,
    reply_models: type[R] | tuple[type[Message], ...],
    timeout_s: float = 10.0,
    parameters: dict[str, str] | None = None,
) -> Message:
    """Query ``key`` with ``msg`` and decode the first reply as one of ``reply_models``.

    Raises :class:`RemoteError` on an error reply (its code), on a reply it cannot read
    (``bad_reply``) or on no reply (``no_reply``: at once when nothing serves the key, or after
    ``timeout_s``). The query carries the episode lease this thread acts under, if any.
    """
    models = reply_models if isinstance(reply_models, tuple) else (reply_models,)
    payload, attachment = encode(msg, request_credential())
    selector = key + ("?" + ";".join(f"{k}={v}" for k, v in parameters.items()) if parameters else "")
    started = time.monotonic()
    replies = session.get(
        selector, payload=shared_payload(payload), attachment=attachment, timeout=timeout_s,
        congestion_control=zenoh.CongestionControl.BLOCK, express=True,
    )
    for reply in replies:
        if reply.ok is not None:
            return _decode_any(reply.ok, models)
        err = decode_error(_bytes(reply.err.payload))
        if (err.code, err.message) != ZENOH_TIMEOUT:
            raise RemoteError(err.code, err.message)
    if time.monotonic() - started < NO_REPLY_AT_ONCE * timeout_s:
        raise RemoteError("no_reply", f"no reply on {key}: the {_service_of(key)} is not running / returned nothing")
    raise RemoteError("no_reply", f"no reply on {key} within {timeout_s:.1f} s")


def _reply_error(query: zenoh.Query, code: str, message: str) -> None:
    query.reply_err(encode_error(ErrorReply(code=code, message=message)))


def _credential(attachment: bytes | None) -> Credential:
    """The lease credential of a message already decoded (so its header is known to be sound)."""
    try:
        return read_credential(from_json(attachment)) if attachment else NO_CREDENTIAL
    except (ValueError, RecursionError):
        return NO_CREDENTIAL


def _relative_key(key: str) -> str:
    """``zgrasp/<robot>/arm/move`` -> ``arm/move``."""
    parts = key.split("/", 2)
    return parts[2] if len(parts) == 3 else key


def _service_of(key: str) -> str:
    return _relative_key(key).split("/", 1)[0] or key


def _parameters(query: zenoh.Query) -> dict[str, str]:
    text = str(query.parameters or "")
    return dict(p.split("=", 1) if "=" in p else (p, "") for p in text.split(";") if p)


def _checked_parameters(key: str, query: zenoh.Query) -> dict[str, str]:
    """The selector's parameters, validated against the key's model (``bad_request`` if they fail)."""
    parameters = _parameters(query)
    model = SELECTORS.get(_relative_key(key))
    if model is not None:
        try:
            model.model_validate(parameters)
        except ValidationError as e:
            first = e.errors()[0]
            where = ".".join(map(str, first["loc"])) or "selector"
            raise MessageError(f"selector parameter {where}: {first['msg']}") from None
    return parameters


def _decode_any(sample: zenoh.Sample, models: tuple[type[Message], ...]) -> Message:
    try:
        return decode_any(_bytes(sample.payload), _bytes(sample.attachment), models)
    except MessageError as e:
        raise RemoteError("bad_reply", f"unreadable reply: {e}") from None


def declare_alive(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """Hold a liveliness token while the service runs."""
    return session.liveliness().declare_token(key)


def alive_keys(session: zenoh.Session, selector: str, timeout_s: float = 1.0) -> list[str]:
    """The liveliness tokens currently held under ``selector``."""
    return sorted(str(r.ok.key_expr) for r in session.liveliness().get(selector, timeout=timeout_s) if r.ok is not None)


def wait_alive(session: zenoh.Session, keys: list[str], timeout_s: float) -> list[str]:
    """Wait until every key in ``keys`` is alive; return those still missing after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    missing = list(keys)
    while missing and time.monotonic() < deadline:
        live = set()
        for k in missing:
            live.update(alive_keys(session, k, timeout_s=0.5))
        missing = [k for k in missing if k not in live]
        if missing:
            time.sleep(0.1)
    return missing


def wait_gone(session: zenoh.Session, keys: list[str], timeout_s: float) -> list[str]:
    """Wait until no key in ``keys`` is alive; return those still alive after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    present = list(keys)
    while present and time.monotonic() < deadline:
        present = [k for k in present if alive_keys(session, k, timeout_s=0.5)]
        if present:
            time.sleep(0.1)
    return present


def _bytes(z: zenoh.ZBytes | None) -> bytes | None:
    return None if z is None else z.to_bytes()
