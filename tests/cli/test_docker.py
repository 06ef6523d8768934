"""The image build: a failed step fails the build, and the build context leaves out the venv,
runs and caches (no Docker engine here: the files are checked the way Docker reads them)."""

from __future__ import annotations

import fnmatch

import pytest

from .conftest import REPO

SENT = ["common/config.py", "zgrasp/config", "config/robot.toml", "pyproject.toml", "scripts/setup-system.sh"]
LEFT_OUT = [".venv/bin/python", "runs/ep1/episode.rrd", "bench/out/sim.md", "build/lib/common/config.py",
            "zgrasp.egg-info/PKG-INFO", "services/sim/__pycache__/world.cpython-311.pyc", ".pytest_cache/v/x", ".git/HEAD"]


def matches(prefix: str, pattern: str) -> bool:
    """``pattern`` against one path (``**/`` matches any number of leading folders)."""
    if pattern.startswith("**/"):
        parts = prefix.split("/")
        return any(fnmatch.fnmatchcase("/".join(parts[i:]), pattern[3:]) for i in range(len(parts)))
    return fnmatch.fnmatchcase(prefix, pattern)


def excluded(path: str, patterns: list[str]) -> bool:
    """Docker's rule: the last matching pattern wins; a pattern matches a path or any folder above it."""
    parts = path.split("/")
    prefixes = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)]
    verdict = False
    for pattern in patterns:
        negate, pattern = pattern.startswith("!"), pattern.lstrip("!").rstrip("/")
        if any(matches(prefix, pattern) for prefix in prefixes):
            verdict = not negate
    return verdict


@pytest.fixture(scope="module")
def patterns() -> list[str]:
    lines = (REPO / ".dockerignore").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]


@pytest.mark.parametrize("path", LEFT_OUT)
def test_context_leaves_out(path, patterns):
    assert excluded(path, patterns)


@pytest.mark.parametrize("path", SENT)
def test_context_keeps(path, patterns):
    assert not excluded(path, patterns)


def test_no_build_step_hides_a_failure():
    steps = [line for line in (REPO / "Dockerfile").read_text().splitlines() if line.startswith("RUN ")]
    assert steps and not any("|| true" in step or "; true" in step for step in steps)
