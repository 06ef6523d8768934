"""``grasp serve NAME``: run one service process (or the Zenoh router) in the foreground."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading

from zgrasp.common.keys import SERVICES

ROLES = {
    "router": "the Zenoh router every service connects to",
    "sim": "the SAPIEN world behind hardware-level keys (physics, UR5, gripper, depth camera, object)",
    "camera": "depth frame -> point cloud stamped with T_world_sensor, published on camera/cloud",
    "planner": "the grasp planners (the paper's force balance and the others) behind planner/plan",
    "arm": "IK, collision-checked trajectories and their execution behind arm/move",
    "gripper": "open / close with width and force behind gripper/command",
    "executive": "runs one grasp episode per request on executive/run",
    "ros_bridge": "optional: clouds and grasps as ROS 2 messages (not started by `grasp up`)",
}
PROCESSES = ("router", *SERVICES, "ros_bridge")


def usage() -> str:
    lines = ["usage: grasp serve NAME [options]   (grasp serve NAME --help for its options)", "",
             "Runs one process in the foreground until SIGINT/SIGTERM (what `grasp up` and compose run).", "",
             "processes:"]
    lines += [f"  {name:<10} {ROLES.get(name, '')}" for name in PROCESSES]
    return "\n".join(lines)


def serve_router(argv: list[str]) -> int:
    from zgrasp.common.config import ConfigError
    from zgrasp.common.transport import open_router, router_endpoint

    parser = argparse.ArgumentParser(prog="grasp serve router", description=ROLES["router"])
    parser.add_argument("--listen", default=None, help="endpoint to listen on (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                        help="another router to join, e.g. another host's tcp/HOST:7447 (repeatable); "
                             "retried until it answers")
    parser.add_argument("--zenoh-config", default=None,
                        help="Zenoh config file merged under zgrasp's defaults (default $ZGRASP_ZENOH_CONFIG)")
    args = parser.parse_args(argv)
    endpoint = args.listen or router_endpoint()
    try:
        session = open_router(endpoint, config_file=args.zenoh_config, connect=args.connect)
    except ConfigError as e:
        print(f"grasp serve router: {e}", file=sys.stderr)
        return 2
    joined = f", joining {', '.join(args.connect)}" if args.connect else ""
    print(f"[router] listening on {endpoint}{joined}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    session.close()
    return 0


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if not argv or argv[0] not in PROCESSES:
        print(usage(), file=sys.stderr)
        return 2
    name, rest = argv[0], argv[1:]
    if name == "router":
        return serve_router(rest)
    return int(importlib.import_module(f"zgrasp.services.{name}.service").main(rest) or 0)
