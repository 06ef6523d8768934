"""``grasp status``: the services that hold a liveliness token, per robot."""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict

from zgrasp.common.config import ConfigError
from zgrasp.common.keys import ALL_ROBOTS_ALIVE, SERVICES
from zgrasp.common.transport import (
    ZENOH_CONFIG_ENV,
    RemoteError,
    alive_keys,
    open_session,
    router_endpoint,
)


def live_services(router: str | None = None, timeout_s: float = 1.0,
                  zenoh_config: str | None = None) -> dict[str, list[str]]:
    """``{robot: [service, ...]}`` for every live token under ``zgrasp/*/alive/*`` (none when no
    router answers)."""
    try:
        session = open_session(router, wait_for_router=False, config_file=zenoh_config)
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
    parser.add_argument("--zenoh-config", default=None, metavar="FILE",
                        help=f"Zenoh config (JSON5), e.g. certs/operator.json5 (default ${ZENOH_CONFIG_ENV})")
    args = parser.parse_args(argv)
    try:
        live = live_services(args.router, zenoh_config=args.zenoh_config)
    except ConfigError as e:
        print(f"grasp status: {e}", file=sys.stderr)
        return 2
    if not live:
        print(f"no zgrasp services on {args.router or router_endpoint()} (start them with `grasp up`)")
        return 1
    for robot, services in sorted(live.items()):
        missing = [s for s in SERVICES if s not in services]
        print(f"{robot}: {' '.join(sorted(services))}" + (f"   (missing: {' '.join(missing)})" if missing else ""))
    return 0
