"""docker-compose.yml's real-cell profile: valid, off by default, and every real backend selected
with its device address taken from the environment (robot id cell0, no simulator)."""

import shutil
import subprocess

import pytest
import yaml

from tests.realcell.conftest import REPO

CELL = {"camera-cell": "backend=realsense", "arm-cell": "backend=ur_rtde", "gripper-cell": "backend=robotiq_2f85"}


@pytest.fixture(scope="module")
def services():
    tool = shutil.which("docker-compose")
    if tool is None:
        pytest.fail("docker-compose not installed: `make setup` installs it (scripts/setup-system.sh)")
    env = {"PATH": "/usr/bin:/bin", "ZGRASP_UR_IP": "192.0.2.10", "ZGRASP_CAMERA_SERIAL": "123456789"}
    out = subprocess.run([tool, "-f", str(REPO / "docker-compose.yml"), "config"], capture_output=True, text=True,
                         env=env, check=False)
    assert out.returncode == 0, out.stderr
    return yaml.safe_load(out.stdout)["services"]


def test_real_cell_services_are_in_the_profile_only_and_use_the_real_backends(services):
    cell = {n: s for n, s in services.items() if "real-cell" in s.get("profiles", [])}
    assert set(cell) == {*CELL, "planner-cell", "executive-cell", "ros-bridge-cell"}
    assert "sim" not in {s["command"][2] for s in cell.values() if s["command"][0] == "grasp"}
    for name, backend in CELL.items():
        command = cell[name]["command"]
        assert command[command.index("--robot") + 1] == "cell0" and backend in command
    assert "backends.ur_rtde.robot_ip=192.0.2.10" in cell["arm-cell"]["command"]
    assert "backends.robotiq_2f85.host=192.0.2.10" in cell["gripper-cell"]["command"]
    assert "backends.realsense.serial=123456789" in cell["camera-cell"]["command"]


def test_the_default_stack_is_untouched(services):
    default = {n for n, s in services.items() if not s.get("profiles")}
    assert default == {"router", "sim", "arm", "gripper", "camera", "planner", "executive"}
