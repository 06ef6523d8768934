"""``grasp``: one command line for the whole system. Each subcommand lives with the code it runs."""

from __future__ import annotations

import importlib
import sys

# subcommand -> (module with a ``main(argv) -> int``, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("services.planner.cli", "plan a grasp from one point cloud file (offline)"),
    "doctor": ("services.sim.doctor", "say which Vulkan device renders, or why none does"),
    "serve": ("zgrasp.serve", "run one service process (sim, camera, planner, arm, gripper, executive, router)"),
    "up": ("zgrasp.launcher", "start the whole stack as local processes"),
    "status": ("zgrasp.status", "list the live services"),
    "run": ("zgrasp.episode", "run one grasp episode against a running stack (or start one)"),
    "replay": ("zgrasp.replay", "open an episode's recording in the Rerun viewer"),
    "demo": ("zgrasp.demo", "start the stack, run one episode, print the verdict and recording"),
    "bench": ("zgrasp.bench", "evaluate success rate, views and latency over the object library"),
}


def usage() -> str:
    lines = ["usage: grasp <command> [options]", "", "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f"grasp: unknown command {name!r}\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
