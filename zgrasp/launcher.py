"""``grasp up``: the whole stack as local processes — the same services docker-compose.yml starts —
supervised: a process that dies is restarted with back-off (or, with ``--set on_service_death=stop``,
the stack stops); stopping lets the episode in progress write its result first. See
``zgrasp/supervisor.py``."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path

from zgrasp.common.config import ConfigError, add_param_flags, service_params
from zgrasp.common.transport import (
    ZENOH_CONFIG_ENV,
    router_endpoint,
    session_config,
)
from zgrasp.stack import START_ORDER, Stack
from zgrasp.supervisor import Supervisor, SupervisorParams


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="grasp up", description=__doc__)
    parser.add_argument("--robot", default="sim0")
    parser.add_argument("--router", default=None, help="router endpoint (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    parser.add_argument("--no-router", action="store_true", help="join a router that is already running")
    parser.add_argument("--services", default=",".join(START_ORDER), help="comma-separated subset to start")
    parser.add_argument("--ready-timeout-s", type=float, default=180.0)
    parser.add_argument("--runs-dir", default="runs", help="every service's runs directory: where episodes are written")
    parser.add_argument("--zenoh-config", default=os.environ.get(ZENOH_CONFIG_ENV), metavar="FILE",
                        help="Zenoh config (JSON5) for every process; '{name}' in the path is the process name "
                             "(router, sim, …, operator for this command's own session), e.g. certs/{name}.json5 "
                             f"from `grasp certs` (default ${ZENOH_CONFIG_ENV})")
    add_param_flags(parser)
    return parser.parse_args(argv)


def check_config(stack: Stack) -> None:
    """Every process's Zenoh config readable and complete (a tls/ endpoint has certificates), before
    anything starts: one ConfigError line instead of a traceback in a child's log."""
    for name in ("router", *stack.services) if stack.start_router else stack.services:
        mode = "router" if name == "router" else "client"
        session_config(mode, **{"listen" if mode == "router" else "connect": [stack.router]},
                       config_file=stack.config_for(name))


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    runs_dir = Path(args.runs_dir).resolve()
    stack = Stack(robot=args.robot, router=args.router or router_endpoint(), start_router=not args.no_router,
                  services=tuple(s for s in args.services.split(",") if s), log=sys.stdout,
                  zenoh_config=args.zenoh_config, runs_dir=runs_dir)
    try:
        params = service_params(SupervisorParams, "supervisor", args)
        check_config(stack)
    except ConfigError as e:
        print(f"grasp up: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        stack.start(args.ready_timeout_s)
    except (RuntimeError, TimeoutError) as e:
        print(f"grasp up: {e}", file=sys.stderr)
        return 1
    print(f"grasp up: stack {args.robot} ready on {stack.router} — Ctrl-C to stop", flush=True)

    def say(line: str) -> None:
        print(f"[supervisor] {line}", flush=True)

    supervisor = Supervisor(stack, params, runs_dir, say)
    try:
        return supervisor.run(stop.wait)
    finally:
        supervisor.stop_stack()

