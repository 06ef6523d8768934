"""``grasp serve NAME``: run one service process (or the Zenoh router) in the foreground."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading

from common.keys import SERVICES
from common.transport import open_router, router_endpoint

PROCESSES = ("router", *SERVICES)


def serve_router(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp serve router", description="the Zenoh router every service connects to")
    parser.add_argument("--listen", default=None, help="endpoint to listen on (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    args = parser.parse_args(argv)
    endpoint = args.listen or router_endpoint()
    session = open_router(endpoint)
    print(f"[router] listening on {endpoint}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    session.close()
    return 0


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in PROCESSES:
        print(f"usage: grasp serve {{{'|'.join(PROCESSES)}}} [options]", file=sys.stderr)
        return 2
    name, rest = argv[0], argv[1:]
    if name == "router":
        return serve_router(rest)
    return int(importlib.import_module(f"services.{name}.service").main(rest) or 0)
