"""CLI habits: ``--version``, ``--help`` that only prints help, endpoints checked with a one-line error."""

from __future__ import annotations

import json
import tomllib

import pytest
import zenoh

from zgrasp.cli import SUBCOMMANDS
from zgrasp.common.keys import SERVICES
from zgrasp.common.transport import check_endpoint
from zgrasp.serve import PROCESSES

from .conftest import REPO

HELP_COMMANDS = [[name] for name in SUBCOMMANDS] + [["serve", name] for name in PROCESSES]


def test_version_is_the_project_version(grasp):
    expected = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    out = grasp("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"grasp (zgrasp) {expected}"


@pytest.mark.parametrize("command", HELP_COMMANDS, ids=" ".join)
def test_help_prints_help_and_does_nothing_else(grasp, command):
    out = grasp(*command, "--help")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: grasp {' '.join(command)}"), out.stdout[:200]
    assert out.stderr == ""
    assert list(grasp.cwd.iterdir()) == [], "--help left files behind"
    assert "Vulkan ICD manifests" not in out.stdout  # what the doctor prints once it runs


def test_serve_help_lists_every_process(grasp):
    out = grasp("serve", "--help")
    listed = {line.split()[0] for line in out.stdout.splitlines() if line.startswith("  ")}
    assert listed == {"router", *SERVICES} | set(PROCESSES)


@pytest.mark.parametrize("args, env", [
    (["run", "--router", "127.0.0.1:7481"], {}),
    (["up", "--router=127.0.0.1"], {}),
    (["serve", "router", "--listen", "tcp/127.0.0.1:99999"], {}),
    (["status"], {"ZGRASP_ROUTER": "localhost:7447"}),
])
def test_bad_endpoint_is_one_line_showing_the_form(grasp, args, env):
    out = grasp(*args, env=env)
    assert out.returncode == 2
    assert out.stdout == "" and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "tcp/HOST:PORT" in out.stderr and "Json5" not in out.stderr
    assert list(grasp.cwd.iterdir()) == [], "a process started before the endpoint was checked"


def zenoh_parses(endpoint: str) -> bool:
    try:
        zenoh.Config().insert_json5("connect/endpoints", json.dumps([endpoint]))
    except zenoh.ZError:
        return False
    return True


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:7447",
                                      "udp/127.0.0.1:7447", "tls/127.0.0.1:7447"])
def test_check_endpoint_accepts_what_zenoh_accepts(endpoint):
    assert zenoh_parses(endpoint)
    assert check_endpoint(endpoint) == endpoint


@pytest.mark.parametrize("endpoint", ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp127.0.0.1:7447", "", "tcp/:7447",
                                      "tcp/127.0.0.1:70000", "tcp/127.0.0.1:7447 "])
def test_check_endpoint_rejects_with_the_expected_form(endpoint):
    with pytest.raises(ValueError, match="tcp/HOST:PORT"):
        check_endpoint(endpoint)
