"""``grasp``: one command line for the whole system. Each subcommand lives with the code it runs."""

from __future__ import annotations

import importlib
import os
import sys

ENDPOINT_FLAGS = ("--router", "--listen")
# Every grasp process's environment unless the user's own sets it (applied before a subcommand
# imports numpy; zgrasp/stack.py gives its services the same): one OpenBLAS thread. zgrasp's
# matrices are a few thousand rows by 3, where a second thread gains nothing and spins on a core
# between products: the planner used 4.4 s of CPU for 2.2 s of planning with two, 2.1 s with one.
PROCESS_ENV_DEFAULTS = {"OPENBLAS_NUM_THREADS": "1"}
OFFLINE = ("plan", "doctor", "replay", "certs", "calibrate")  # no Zenoh session: no endpoint to check

# subcommand -> (module with a ``main(argv) -> int``, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("zgrasp.services.planner.cli", "plan a grasp from one point cloud file (offline)"),
    "doctor": ("zgrasp.services.sim.doctor", "say which Vulkan device renders, or why none does"),
    "serve": ("zgrasp.serve", "run one service process (sim, camera, planner, arm, gripper, executive, router)"),
    "up": ("zgrasp.launcher", "start the whole stack as local processes"),
    "status": ("zgrasp.status", "list the live services"),
    "run": ("zgrasp.episode", "run one grasp episode against a running stack (or start one)"),
    "replay": ("zgrasp.replay", "open an episode's recording in the Rerun viewer"),
    "demo": ("zgrasp.demo", "start the stack, run one episode, print the verdict and recording"),
    "bench": ("zgrasp.bench", "evaluate success rate, views and latency over the object library"),
    "certs": ("zgrasp.certs", "make a small CA and per-service certificates + Zenoh configs for mTLS"),
    "calibrate": ("zgrasp.calibrate", "import a hand-eye calibration (4x4 or easy_handeye YAML) into config/robot.toml"),
    "record": ("zgrasp.record", "record the camera's clouds and the arm's joint states to MCAP (ROS 2 messages)"),
}


def usage() -> str:
    lines = ["usage: grasp [--version] <command> [options]   (grasp <command> --help for its options)", "",
             "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # ~70 ms: only for --version

    try:
        return version("zgrasp")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def bad_endpoint(argv: list[str]) -> str | None:
    """The error for the first ``--router``/``--listen`` value (or ``$ZGRASP_ROUTER``) that is not an
    endpoint, checked before any subcommand starts a process with it."""
    from zgrasp.common.transport import ROUTER_ENV, check_endpoint

    values = [(f"${ROUTER_ENV}", os.environ[ROUTER_ENV])] if os.environ.get(ROUTER_ENV) else []
    for i, arg in enumerate(argv):
        flag, eq, value = arg.partition("=")
        if flag in ENDPOINT_FLAGS:
            values.append((flag, value if eq else (argv[i + 1] if i + 1 < len(argv) else "")))
    for source, value in values:
        try:
            check_endpoint(value)
        except ValueError as e:
            return f"{source}: {e}"
    return None


def apply_process_env_defaults() -> None:
    """Set each of :data:`PROCESS_ENV_DEFAULTS` that this process's environment does not (before
    numpy is imported: a ``grasp`` subcommand, a bench script)."""
    for key, value in PROCESS_ENV_DEFAULTS.items():
        os.environ.setdefault(key, value)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] in ("-V", "--version"):
        print(f"grasp (zgrasp) {package_version()}")
        return 0
    name, rest = argv[0], argv[1:]
    apply_process_env_defaults()
    if name not in SUBCOMMANDS:
        print(f"grasp: unknown command {name!r}\n{usage()}", file=sys.stderr)
        return 2
    problem = None if name in OFFLINE or {"-h", "--help"} & set(rest) else bad_endpoint(rest)
    if problem:
        print(f"grasp {name}: {problem}", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
