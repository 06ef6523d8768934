"""``grasp replay <episode id | path.rrd>``: open an episode's recording in the Rerun viewer.

The native viewer needs a display; ``--web`` serves rerun's web viewer instead, for a machine with
none (open the printed address in a browser, through an SSH tunnel from elsewhere). Both bind
their servers to loopback only.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
from pathlib import Path

from zgrasp.common.recording import rerun_cli

DEFAULT_RUNS_DIR = "runs"
LOOPBACK = "127.0.0.1"
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


def find_recording(target: str, runs_dir: str) -> Path:
    """The ``.rrd`` for an episode id (also a bench's ``runs/bench-*/<id>``), or a path given directly."""
    direct = Path(target)
    if direct.suffix == ".rrd" and direct.exists():
        return direct
    for candidate in (Path(runs_dir) / target / "episode.rrd", *Path(runs_dir).glob(f"*/{target}/episode.rrd")):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"no recording for {target!r} under {runs_dir}/ (ids are listed in {runs_dir}/index.jsonl)")


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def replay_hint(episode_id: str, runs_dir: str | Path = DEFAULT_RUNS_DIR) -> str:
    """The ``grasp replay`` command that opens ``episode_id`` from here: with ``--runs-dir`` when the
    runs are not in ``./runs``, with ``--web`` when there is no display."""
    words = ["grasp", "replay", episode_id]
    if Path(runs_dir).resolve() != Path(DEFAULT_RUNS_DIR).resolve():
        words += ["--runs-dir", str(runs_dir)]
    if not has_display():
        words.append("--web")
    return shlex.join(words)


def viewer_command(path: Path, web: bool, web_port: int, grpc_port: int) -> list[str]:
    """The bundled ``rerun`` opening ``path``: native, or serving the web viewer; servers on loopback."""
    command = [rerun_cli(), "--bind", LOOPBACK, "--port", str(grpc_port)]
    if web:
        command += ["--serve-web", "--web-viewer-port", str(web_port)]
    return [*command, str(path)]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="grasp replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("episode", help="episode id (see runs/index.jsonl) or an .rrd path")
    parser.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR)
    parser.add_argument("--print-path", action="store_true", help="only print the recording's path")
    parser.add_argument("--web", action="store_true", help=f"serve the web viewer on {LOOPBACK} (no display needed)")
    parser.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, help="HTTP port of the web viewer")
    parser.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT, help="port of the viewer's data server")
    return parser


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    try:
        path = find_recording(args.episode, args.runs_dir)
    except FileNotFoundError as e:
        print(f"grasp replay: {e}", file=sys.stderr)
        return 2
    if args.print_path:
        print(path)
        return 0
    if not args.web and not has_display():
        print(f"grasp replay: no display here; serve the web viewer instead: grasp replay {shlex.quote(str(path))} --web",
              file=sys.stderr)
        return 2
    if args.web:
        print(f"grasp replay: web viewer at http://{LOOPBACK}:{args.web_port} (from another machine: "
              f"ssh -L {args.web_port}:{LOOPBACK}:{args.web_port} -L {args.grpc_port}:{LOOPBACK}:{args.grpc_port} "
              "this host); Ctrl-C stops it", flush=True)
    try:
        return subprocess.call(viewer_command(path, args.web, args.web_port, args.grpc_port))
    except KeyboardInterrupt:
        return 0
