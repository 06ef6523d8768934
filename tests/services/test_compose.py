"""docker-compose.yml is valid and starts exactly the processes `grasp up` starts."""

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from zgrasp.stack import START_ORDER, service_command

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_ROUTER = "tcp/router:7447"


@pytest.fixture(scope="module")
def compose_config() -> dict:
    tool = shutil.which("docker-compose")
    if tool is None:
        pytest.fail("docker-compose not installed: `make setup` installs it (scripts/setup-system.sh)")
    out = subprocess.run([tool, "-f", str(ROOT / "docker-compose.yml"), "config"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return yaml.safe_load(out.stdout)


def test_compose_validates_and_names_every_service(compose_config):
    """The default profile is the sim stack of `grasp up`; other profiles (the real cell) come on top."""
    default = {n for n, s in compose_config["services"].items() if not s.get("profiles")}
    assert default == {"router", *START_ORDER}


def test_compose_runs_the_same_commands_as_grasp_up(compose_config):
    for name in START_ORDER:
        expected = service_command(name, "sim0", COMPOSE_ROUTER)
        # grasp up runs `python -m zgrasp.cli ...`; the image runs the `grasp` console script.
        assert compose_config["services"][name]["command"] == ["grasp", *expected[3:]], name
    router_cmd = compose_config["services"]["router"]["command"]
    assert router_cmd[:3] == ["grasp", "serve", "router"]
    for name in START_ORDER:
        assert compose_config["services"][name]["environment"]["ZGRASP_ROUTER"] == COMPOSE_ROUTER
