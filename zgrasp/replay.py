"""``grasp replay <episode id | path.rrd>``: open an episode's recording in the Rerun viewer."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from common.recording import rerun_cli


def find_recording(target: str, runs_dir: str) -> Path:
    """The ``.rrd`` for an episode id (also a bench's ``runs/bench-*/<id>``), or a path given directly."""
    direct = Path(target)
    if direct.suffix == ".rrd" and direct.exists():
        return direct
    for candidate in (Path(runs_dir) / target / "episode.rrd", *Path(runs_dir).glob(f"*/{target}/episode.rrd")):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"no recording for {target!r} under {runs_dir}/ (ids are listed in {runs_dir}/index.jsonl)")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp replay", description=__doc__)
    parser.add_argument("episode", help="episode id (see runs/index.jsonl) or an .rrd path")
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--print-path", action="store_true", help="only print the recording's path")
    args = parser.parse_args(argv)
    try:
        path = find_recording(args.episode, args.runs_dir)
    except FileNotFoundError as e:
        print(f"grasp replay: {e}", file=sys.stderr)
        return 2
    if args.print_path:
        print(path)
        return 0
    viewer = rerun_cli()
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        print(f"grasp replay: no display; open it where there is one: rerun {path}", file=sys.stderr)
    return subprocess.call([viewer, str(path)])
