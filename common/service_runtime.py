"""What every service process does the same way: flags, logging, Zenoh session, liveliness token,
the episode recorder, and a clean shutdown on SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Callable, TypeVar

import rerun as rr
import zenoh
from pydantic import BaseModel

from zgrasp.common.config import ConfigError, add_param_flags, service_params
from zgrasp.common.keys import DEFAULT_ROBOT, Keys
from zgrasp.common.messages import EpisodeEvent
from zgrasp.common.messages.lease import Credential, LeaseGuard
from zgrasp.common.recording import EpisodeRecorder, PathError, episode_dir
from zgrasp.common.transport import after_reply, declare_alive, guard_session, open_session, subscribe, unguard_session

RUNS_DIR_ENV = "ZGRASP_RUNS_DIR"
DEFAULT_RUNS_DIR = "runs"
PENDING_LOG_WAIT_S = 30.0  # how long closing a part waits for logs deferred past a reply (a plan's: ~10 ms)


P = TypeVar("P", bound=BaseModel)


def add_runtime_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot id: keys live under zgrasp/<robot>/")
    parser.add_argument("--router", default=None, help="Zenoh router endpoint (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    parser.add_argument("--log-level", default="INFO")
    parser.add_argument("--zenoh-config", default=None,
                        help="Zenoh config file merged under zgrasp's defaults (default $ZGRASP_ZENOH_CONFIG)")
    parser.add_argument("--runs-dir", default=None,
                        help=f"this service's runs directory: episode recordings go under it (default ${RUNS_DIR_ENV} or runs)")


def runs_dir_of(args: argparse.Namespace) -> Path:
    """The service's own runs directory: ``--runs-dir``, else ``$ZGRASP_RUNS_DIR``, else ``runs``."""
    return Path(getattr(args, "runs_dir", None) or os.environ.get(RUNS_DIR_ENV) or DEFAULT_RUNS_DIR).resolve()


class ServiceRuntime:
    """A running service: ``with ServiceRuntime("planner", args) as rt: ...; rt.run_forever()``."""

    def __init__(self, name: str, args: argparse.Namespace):
        self.name = name
        self.keys = Keys(args.robot)
        logging.basicConfig(level=getattr(args, "log_level", "INFO"),
                            format=f"[{name}] %(levelname)s %(name)s: %(message)s")
        self.log = logging.getLogger(f"zgrasp.{name}")
        self.session = open_session(args.router, config_file=getattr(args, "zenoh_config", None))
        self.runs_dir = runs_dir_of(args)
        self.recorder = EpisodeRecorder(name)
        self.lease = LeaseGuard()
        guard_session(self.session, self.lease)
        self._recording_lock = threading.Lock()
        self._recording_token = None
        self._pending_logs = 0
        self._logs_done = threading.Condition()
        self._events = subscribe(self.session, self.keys.executive_events, EpisodeEvent, self._on_episode_event,
                                 with_credential=True)
        self._owner = self.session.liveliness().declare_subscriber(self.keys.alive("executive"), self._on_executive)
        self._stop = threading.Event()
        self._token = None

    def _on_episode_event(self, ev: EpisodeEvent, cred: Credential) -> None:
        # Only the executive holding the episode's lease opens and closes recordings; the part goes
        # where this service's own runs directory and the checked names say, never where a message says.
        if ev.phase == "begin":
            if not self.lease.begin(ev.episode_id, cred):
                self.log.warning("ignored 'begin' of %s: another episode holds the robot", ev.episode_id)
                return
            try:
                where = episode_dir(self.runs_dir, ev.runs_subdir, ev.episode_id)
            except PathError as e:
                self.log.warning("not recording episode %s: %s", ev.episode_id, e)
                return
            self._open_part(ev, where)
        elif ev.phase == "end":
            if not self.lease.end(cred):
                self.log.warning("ignored 'end' of %s: not from the executive that owns the episode", ev.episode_id)
                return
            self._close_part()

    def _on_executive(self, sample: zenoh.Sample) -> None:
        """The executive's liveliness token went away: its episode's lease and recording end with it."""
        if sample.kind == zenoh.SampleKind.DELETE and self.lease.release():
            self.log.warning("the executive is gone: its episode's lease is released")
            self._close_part()

    def log_after_reply(self, fn: Callable[[rr.RecordingStream], None]) -> None:
        """``fn(rec)`` on the open episode part once the reply being prepared has gone (the caller does
        not wait for the logging); the part closes only after it has run."""
        if not self.recorder.active:
            return
        with self._logs_done:
            self._pending_logs += 1

        def log_now() -> None:
            try:
                self.recorder.with_stream(fn)
            finally:
                with self._logs_done:
                    self._pending_logs -= 1
                    self._logs_done.notify_all()

        after_reply(log_now)

    def _wait_for_pending_logs(self) -> None:
        with self._logs_done:
            if not self._logs_done.wait_for(lambda: self._pending_logs == 0, timeout=PENDING_LOG_WAIT_S):
                self.log.warning("closing the recording part with %d log(s) still pending", self._pending_logs)

    # The recording token tells the executive this service's part is open (begin) or complete on
    # disk (end), so it merges only finished parts.
    def _open_part(self, ev: EpisodeEvent, where: Path) -> None:
        self._wait_for_pending_logs()  # the last episode's logs go in its own part
        with self._recording_lock:
            self.recorder.begin(ev.episode_id, ev.recording_id, str(where), ev.start_wall_s)
            if self._recording_token is None:
                self._recording_token = declare_alive(self.session, self.keys.recording(self.name))

    def _close_part(self) -> None:
        self._wait_for_pending_logs()
        with self._recording_lock:
            self.recorder.end()
            if self._recording_token is not None:
                self._recording_token.undeclare()
                self._recording_token = None

    def __enter__(self) -> "ServiceRuntime":
        return self

    def announce(self) -> None:
        """Declare the liveliness token: from now on the service is ready to serve."""
        self._token = declare_alive(self.session, self.keys.alive(self.name))
        self.log.info("ready (robot %s)", self.keys.robot)

    def run_forever(self) -> None:
        if self._token is None:
            self.announce()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self._stop.set())
        self._stop.wait()

    def stop(self) -> None:
        self._stop.set()

    def __exit__(self, *exc) -> None:
        unguard_session(self.session)
        self.recorder.end()
        if self._token is not None:
            self._token.undeclare()
        self.session.close()


def run_service(name: str, description: str, params_model: type[P],
                build: Callable[["ServiceRuntime", P], object], argv: list[str] | None = None) -> int:
    """The ``main`` of a service: flags, parameters (``config/<name>.toml``, ``--params``, ``--set``),
    the runtime, ``build(rt, params)`` to declare its keys, then serve until SIGINT/SIGTERM.

    ``build`` may return an object with a ``close()``, called on the way out.
    """
    parser = argparse.ArgumentParser(prog=f"grasp serve {name}", description=description)
    add_runtime_flags(parser)
    add_param_flags(parser)
    args = parser.parse_args(argv)
    try:
        params = service_params(params_model, name, args)
        runtime = ServiceRuntime(name, args)
    except ConfigError as e:
        print(f"grasp serve {name}: {e}", file=sys.stderr)
        return 2
    with runtime as rt:
        service = build(rt, params)
        try:
            rt.run_forever()
        finally:
            close = getattr(service, "close", None)
            if callable(close):
                close()
    return 0
