"""``grasp run``: one grasp episode against a running stack, or against one it starts for itself."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeRequest, EpisodeResult
from zgrasp.common.transport import RemoteError, open_session, request, router_endpoint
from zgrasp.replay import replay_hint
from zgrasp.stack import Stack
from zgrasp.status import live_services

EPISODE_TIMEOUT_S = 600.0


def run_episode(req: EpisodeRequest, robot: str, router: str | None = None, timeout_s: float = EPISODE_TIMEOUT_S,
                zenoh_config: str | None = None) -> EpisodeResult:
    """Ask the executive of ``robot`` to run one episode and wait for its result."""
    session = open_session(router, wait_for_router=False, config_file=zenoh_config)
    try:
        return request(session, Keys(robot).executive_run, req, EpisodeResult, timeout_s=timeout_s)
    finally:
        session.close()


def describe(result: EpisodeResult, runs_dir: str | Path = "runs") -> str:
    verdict = "SUCCESS" if result.success else f"FAILED in {result.failure_phase}: {result.failure_reason}"
    return (f"episode {result.episode_id}: {verdict}\n"
            f"  object {result.object} seed {result.seed}, views used {result.views_used}, "
            f"wall time {result.wall_time_s:.1f} s\n  recording: {result.recording}\n"
            f"  replay it:  {replay_hint(result.episode_id, runs_dir)}")


def add_episode_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", default="water_bottle",
                        help="library object name, procedural name (proc-heldout-0007) or a watertight mesh file in metres")
    parser.add_argument("--seed", type=int, default=0, help="seed of the object's random pose")
    parser.add_argument("--max-views", type=int, default=2)
    parser.add_argument("--planner", default=None, help="planner name (default: the planner service's default)")
    parser.add_argument("--robot", default="sim0")
    parser.add_argument("--router", default=None)
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--zenoh-config", default=None, help="Zenoh config file (default $ZGRASP_ZENOH_CONFIG)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--dry-run", action="store_true",
                        help="look, plan and check every move with the arm's own checks, record it all, move nothing")


def object_name(text: str) -> str:
    """The name to send for ``--object``: a mesh file is checked and registered with the sim here, on
    the client, by content hash (``zgrasp.services.sim.mesh_object``); the request carries only its name."""
    from zgrasp.services.sim import mesh_object

    if not mesh_object.looks_like_mesh_path(text):
        return text
    from zgrasp.services.sim.params import load_sim_params

    return mesh_object.register_mesh_file(text, load_sim_params())


def run_with_stack(args: argparse.Namespace) -> EpisodeResult:
    """Use the running stack if there is one, else start one for this episode."""
    chosen = {"planner": args.planner} if args.planner else {}
    req = EpisodeRequest(object=object_name(args.object), seed=args.seed, max_views=args.max_views,
                         runs_dir=str(Path(args.runs_dir).resolve()), dry_run=args.dry_run, **chosen)
    router = args.router or router_endpoint()
    if "executive" in live_services(router, zenoh_config=args.zenoh_config).get(args.robot, []):
        return run_episode(req, args.robot, router, zenoh_config=args.zenoh_config)
    print(f"no running stack for {args.robot} on {router}: starting one (first start renders a new scene: ~10-30 s)",
          file=sys.stderr, flush=True)
    with Stack(robot=args.robot, router=router, log_dir=Path(args.runs_dir) / "logs", runs_dir=Path(args.runs_dir),
               zenoh_config=args.zenoh_config):
        return run_episode(req, args.robot, router, zenoh_config=args.zenoh_config)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp run", description=__doc__)
    add_episode_flags(parser)
    args = parser.parse_args(argv)
    Path(args.runs_dir).mkdir(parents=True, exist_ok=True)
    try:
        result = run_with_stack(args)
    except (RemoteError, RuntimeError, TimeoutError, ValueError) as e:
        print(f"grasp run: {e}", file=sys.stderr)
        return 2
    print(json.dumps(result.header_fields(), indent=2) if args.json else describe(result, args.runs_dir))
    return 0 if result.success else 1
