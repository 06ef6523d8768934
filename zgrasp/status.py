"""``grasp status``: the services that hold a liveliness token, per robot."""

from __future__ import annotations

import argparse
from collections import defaultdict

from common.keys import ALL_ROBOTS_ALIVE, SERVICES
from common.transport import RemoteError, alive_keys, open_session, router_endpoint


def live_services(router: str | None = None, timeout_s: float = 1.0) -> dict[str, list[str]]:
    """``{robot: [service, ...]}`` for every live token under ``zgrasp/*/alive/*``."""
    try:
        session = open_session(router, wait_for_router=False)
    except RemoteError:
        return {}
    try:
        found: dict[str, list[str]] = defaultdict(list)
        for key in alive_keys(session, ALL_ROBOTS_ALIVE, timeout_s):
            _, robot, _, service = key.split("/", 3)
            found[robot].append(service)
        return dict(found)
    finally:
        session.close()


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp status", description=__doc__)
    parser.add_argument("--router", default=None)
    args = parser.parse_args(argv)
    live = live_services(args.router)
    if not live:
        print(f"no zgrasp services on {args.router or router_endpoint()} (start them with `grasp up`)")
        return 1
    for robot, services in sorted(live.items()):
        missing = [s for s in SERVICES if s not in services]
        print(f"{robot}: {' '.join(sorted(services))}" + (f"   (missing: {' '.join(missing)})" if missing else ""))
    return 0
