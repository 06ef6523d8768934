"""``grasp up``: the whole stack as local processes — the same services docker-compose.yml starts."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from common.transport import router_endpoint
from zgrasp.stack import START_ORDER, Stack


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp up", description=__doc__)
    parser.add_argument("--robot", default="sim0")
    parser.add_argument("--router", default=None, help="router endpoint (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    parser.add_argument("--no-router", action="store_true", help="join a router that is already running")
    parser.add_argument("--services", default=",".join(START_ORDER), help="comma-separated subset to start")
    parser.add_argument("--ready-timeout-s", type=float, default=180.0)
    args = parser.parse_args(argv)
    stack = Stack(robot=args.robot, router=args.router or router_endpoint(), start_router=not args.no_router,
                  services=tuple(s for s in args.services.split(",") if s), log=sys.stdout)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        stack.start(args.ready_timeout_s)
    except (RuntimeError, TimeoutError) as e:
        print(f"grasp up: {e}", file=sys.stderr)
        return 1
    print(f"grasp up: stack {args.robot} ready on {stack.router} — Ctrl-C to stop", flush=True)
    dead: list[str] = []
    while not stop.wait(0.5):
        dead = stack.dead()
        if dead:
            print(f"grasp up: service(s) died: {', '.join(dead)}; stopping", file=sys.stderr)
            break
    stack.stop()
    return 1 if dead else 0
