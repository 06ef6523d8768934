"""``grasp demo``: start the stack, run one episode, print the verdict and where the recording is."""

from __future__ import annotations

import argparse

from zgrasp.episode import add_episode_flags, describe, run_with_stack


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp demo", description=__doc__)
    add_episode_flags(parser)
    args = parser.parse_args(argv)
    result = run_with_stack(args)
    print(describe(result, args.runs_dir))
    return 0 if result.success else 1
