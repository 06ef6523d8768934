"""What every service process does the same way: flags, logging, Zenoh session, liveliness token,
the episode recorder, and a clean shutdown on SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from typing import Callable, TypeVar

from pydantic import BaseModel

from common.config import ConfigError, add_param_flags, service_params

from common.keys import DEFAULT_ROBOT, Keys
from common.messages import EpisodeEvent
from common.recording import EpisodeRecorder
from common.transport import declare_alive, open_session, subscribe


P = TypeVar("P", bound=BaseModel)


def add_runtime_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot id: keys live under zgrasp/<robot>/")
    parser.add_argument("--router", default=None, help="Zenoh router endpoint (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    parser.add_argument("--log-level", default="INFO")


class ServiceRuntime:
    """A running service: ``with ServiceRuntime("planner", args) as rt: ...; rt.run_forever()``."""

    def __init__(self, name: str, args: argparse.Namespace):
        self.name = name
        self.keys = Keys(args.robot)
        logging.basicConfig(level=getattr(args, "log_level", "INFO"),
                            format=f"[{name}] %(levelname)s %(name)s: %(message)s")
        self.log = logging.getLogger(f"zgrasp.{name}")
        self.session = open_session(args.router)
        self.recorder = EpisodeRecorder(name)
        self._events = subscribe(self.session, self.keys.executive_events, EpisodeEvent, self._on_episode_event)
        self._stop = threading.Event()
        self._token = None
        self._recording_token = None

    def _on_episode_event(self, ev: EpisodeEvent) -> None:
        # The recording token tells the executive this service's part is open (begin) or
        # complete on disk (end), so it merges only finished parts.
        if ev.phase == "begin" and ev.episode_dir:
            self.recorder.begin(ev.episode_id, ev.recording_id, ev.episode_dir, ev.start_wall_s)
            self._recording_token = declare_alive(self.session, self.keys.recording(self.name))
        elif ev.phase == "end":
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
    except ConfigError as e:
        print(f"grasp serve {name}: {e}", file=sys.stderr)
        return 2
    with ServiceRuntime(name, args) as rt:
        service = build(rt, params)
        try:
            rt.run_forever()
        finally:
            close = getattr(service, "close", None)
            if callable(close):
                close()
    return 0
