"""``grasp plan``: plan a grasp from one point cloud file, offline (the docs/DESIGN.md CLI contract).

    grasp plan CLOUD [--sensor-pose POSE.json] [--params PARAMS.toml] [--set k=v] --json [--rrd OUT.rrd]

Prints the plan as JSON with ``--json`` (else a short summary), optionally writes every step to a
Rerun recording. Bad input exits 2 with one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import uuid

from zgrasp.common.config import ConfigError, add_param_flags
from zgrasp.services.planner.io import CloudError, load_cloud
from zgrasp.services.planner.params import load_planner_params

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line (and exit 2), not the usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CloudError(f"{message} (see grasp plan --help)")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="grasp plan", description="Plan a grasp from one wrist-camera point cloud.")
    parser.add_argument("cloud", metavar="CLOUD", help=".npz (points + T_world_sensor), .ply or .pcd, metres")
    parser.add_argument("--sensor-pose", metavar="POSE.json", help="T_world_sensor as a JSON 4x4 list")
    add_param_flags(parser)
    parser.add_argument("--json", action="store_true", help="print the plan as JSON (the docs/DESIGN.md contract)")
    parser.add_argument("--rrd", metavar="OUT.rrd", help="write every step to this Rerun recording")
    parser.add_argument("--view-index", type=int, default=0, metavar="N",
                        help="views already used for this object (0: a failure asks for a next view)")
    parser.add_argument("--planner", default=None, metavar="NAME",
                        help="planner by name (default: multi_approach; force_balance: the paper's)")
    return parser


def summary(result) -> str:
    """A few human-readable lines about ``result``."""
    lines = [f"{result.kind}: {result.reason}"]
    for rank, g in enumerate(result.ranked_grasps, 1):
        lines.append(f"  #{rank} score {g.score:.3f} ({g.approach}): TCP at "
                     f"{[round(v, 4) for v in g.T_world_tcp[:3, 3].tolist()]} m, approach "
                     f"{[round(v, 3) for v in g.T_world_tcp[:3, 2].tolist()]}, width {g.width_m * 1000:.1f} mm, "
                     f"opening {g.opening_m * 1000:.1f} mm")
    if result.next_view is not None:
        v = result.next_view
        lines.append(f"  next sensor position {[round(x, 4) for x in v.T_world_sensor[:3, 3].tolist()]} m, "
                     f"beta {v.beta_rad:.4f} rad")
    lines.append(f"  planned in {result.timing_ms['total']:.1f} ms")
    return "\n".join(lines)


def write_recording(result, path: str) -> None:
    """Log ``result`` to a new Rerun recording at ``path``."""
    from zgrasp.common.blueprint import plan_blueprint
    from zgrasp.common.recording import open_recording
    from zgrasp.services.planner.rerun_log import log_plan

    rec = open_recording("zgrasp_plan", str(uuid.uuid4()), path)
    rec.send_blueprint(plan_blueprint())
    log_plan(rec, result)
    rec.flush()


def run(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    params = load_planner_params(args.params, args.overrides)
    cloud = load_cloud(args.cloud, args.sensor_pose)
    if args.view_index < 0:
        raise CloudError(f"--view-index must be >= 0, got {args.view_index}")
    from zgrasp.services.planner.registry import PLANNERS  # after validation: bad input fails fast

    name = args.planner or params.planner
    if name not in PLANNERS:
        raise CloudError(f"unknown planner {name!r} ({', '.join(PLANNERS)})")
    result = PLANNERS[name](cloud.points, cloud.T_world_sensor, params, args.view_index, 0)
    if args.rrd:
        write_recording(result, args.rrd)
    print(json.dumps(result.to_dict()) if args.json else summary(result))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``grasp plan``; returns the exit status."""
    try:
        return run(list(sys.argv[1:] if argv is None else argv))
    except (CloudError, ConfigError) as e:
        print(f"grasp plan: {e}".replace("\n", " "), file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:
        print(f"grasp plan: {e}".replace("\n", " "), file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as e:  # never a traceback for a user
        print(f"grasp plan: internal error: {e.__class__.__name__}: {e}".replace("\n", " "), file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
