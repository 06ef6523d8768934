"""Each real backend started with no device, SDK or controller here: exit non-zero with one line
on stderr naming what is missing, and no traceback. An unknown backend lists the known ones."""

import socket

import pytest

from tests.realcell.conftest import run_grasp
from zgrasp.common.backends import BackendError
from zgrasp.services.camera.backends.realsense import pick_serial


def closed_loopback_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nothing listens once the socket is closed


CASES = [
    (["camera", "--set", "backend=realsense"], "needs the pyrealsense2 package: pip install 'zgrasp[realsense]'"),
    (["camera", "--set", "backend=orbbec"], "needs the pyorbbecsdk package: pip install 'zgrasp[orbbec]'"),
    (["camera", "--set", "backend=kinect"], "unknown camera backend 'kinect'; known: sim, replay, realsense, orbbec"),
    (["camera", "--set", "backend=replay", "--set", "backends.replay.path=/nonexistent/bag"],
     "no recording at '/nonexistent/bag'"),
    (["camera", "--set", "backend=realsense", "--set", "backends.realsense.rate_hz=0"],
     "rate_hz: Input should be greater than 0"),
    (["arm", "--set", "backend=ur_rtde"], "needs the controller address: set backends.ur_rtde.robot_ip"),
    (["arm", "--set", "backend=ur_rtde", "--set", "backends.ur_rtde.robot_ip=127.0.0.1"],
     "needs the rtde_receive package: pip install 'zgrasp[ur]'"),
    (["arm", "--set", "backend=ur5e"], "unknown arm backend 'ur5e'; known: sim, ur_rtde, virtual"),
    (["gripper", "--set", "backend=robotiq_2f85"], "needs the controller address: set backends.robotiq_2f85.host"),
    (["gripper", "--set", "backend=hand_e"], "unknown gripper backend 'hand_e'; known: sim, robotiq_2f85"),
]


@pytest.mark.parametrize(("args", "expected"), CASES, ids=[" ".join(a[:3]) + a[-1][-12:] for a, _ in CASES])
def test_backend_without_its_device_fails_at_start_up_in_one_line(router, args, expected):
    out = run_grasp(["serve", *args, "--robot", "startup"], router)
    assert out.returncode == 1, out.stderr
    assert "Traceback" not in out.stderr + out.stdout
    errors = [line for line in out.stderr.splitlines() if line.startswith("grasp serve")]
    assert len(errors) == 1 and expected in errors[0], out.stderr


def test_robotiq_with_no_urcap_listening_names_host_and_port(router):
    port = closed_loopback_port()
    out = run_grasp(["serve", "gripper", "--robot", "startup", "--set", "backend=robotiq_2f85",
                     "--set", "backends.robotiq_2f85.host=127.0.0.1", "--set", f"backends.robotiq_2f85.port={port}"], router)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert f"no Robotiq URCap socket at 127.0.0.1:{port}" in out.stderr.strip().splitlines()[-1]


def test_serial_selection_names_what_is_connected():
    assert pick_serial(["111", "222"], "222", "RealSense") == "222"
    assert pick_serial(["111"], "", "RealSense") == "111"
    with pytest.raises(BackendError, match=r"no RealSense camera with serial 333 connected \(connected: 111, 222\)"):
        pick_serial(["111", "222"], "333", "RealSense")
    with pytest.raises(BackendError, match=r"2 Orbbec cameras connected \(111, 222\): set the serial"):
        pick_serial(["111", "222"], "", "Orbbec")
    with pytest.raises(BackendError, match="no Orbbec camera connected"):
        pick_serial([], "", "Orbbec")


def test_record_with_no_router_says_so_in_one_line(tmp_path):
    endpoint = f"tcp/127.0.0.1:{closed_loopback_port()}"
    out = run_grasp(["record", str(tmp_path / "x.mcap"), "--router", endpoint], endpoint)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [out.stderr.strip()] and f"no Zenoh router at {endpoint}" in out.stderr
    assert not (tmp_path / "x.mcap").exists()
