"""The Robotiq 2F-85 backend, and the gripper service running it, against a loopback TCP server
that speaks the URCap's ASCII protocol (tests/realcell/urcap.py)."""

from types import SimpleNamespace

import pytest

from tests.realcell.conftest import service_process
from tests.realcell.urcap import OPEN_M, FakeURCap
from zgrasp.common.backends import BackendError
from zgrasp.common.keys import Keys
from zgrasp.common.messages import GripperCommand, GripperResult
from zgrasp.common.transport import open_session, request, wait_alive
from zgrasp.services.gripper.robotiq_2f85 import (
    Robotiq2F85,
    Robotiq2F85Config,
    count_to_width,
    width_to_count,
)


@pytest.fixture()
def urcap():
    server = FakeURCap(object_m=0.040)
    yield server
    server.close()


def backend(server) -> Robotiq2F85:
    config = Robotiq2F85Config(host="127.0.0.1", port=server.port, poll_period_s=0.001)
    return Robotiq2F85(config, SimpleNamespace(spec=SimpleNamespace(max_opening_m=OPEN_M)))


def test_counts_map_linearly_between_open_and_closed():
    assert width_to_count(OPEN_M, OPEN_M, 0, 255) == 0 and width_to_count(0.0, OPEN_M, 0, 255) == 255
    assert width_to_count(0.0425, OPEN_M, 0, 255) == 128  # half way (127.5 rounds to even: 128)
    assert count_to_width(255, OPEN_M, 0, 255) == 0.0 and count_to_width(0, OPEN_M, 0, 255) == OPEN_M
    assert width_to_count(0.2, OPEN_M, 0, 255) == 0  # clipped to the hand


def test_activates_then_closes_on_the_object_and_reports_its_width(urcap):
    g = backend(urcap)
    assert "SET ACT 1" in urcap.log
    state = g.drive(0.0, 40.0, settle_s=5.0)
    assert state.object_detected
    assert state.width_m == pytest.approx(0.040, abs=OPEN_M / 255)
    assert "SET POS 255" in urcap.log and "SET GTO 1" in urcap.log
    assert "SET FOR 24" in urcap.log  # (40 - 20) / (235 - 20) * 255 = 23.7 counts
    g.close()


def test_opening_reaches_the_target_without_an_object(urcap):
    g = backend(urcap)
    state = g.drive(OPEN_M, 20.0, settle_s=5.0)
    assert not state.object_detected and state.width_m == pytest.approx(OPEN_M)
    g.close()


def test_the_gripper_service_closes_on_the_object_through_zenoh(router, urcap):
    robot = "robotiq"
    args = ["--set", "backend=robotiq_2f85", "--set", "backends.robotiq_2f85.host=127.0.0.1",
            "--set", f"backends.robotiq_2f85.port={urcap.port}", "--set", "backends.robotiq_2f85.poll_period_s=0.001"]
    client = open_session(router)
    try:
        with service_process("gripper", robot, router, args):
            assert not wait_alive(client, [Keys(robot).alive("gripper")], timeout_s=60)
            result = request(client, Keys(robot).gripper_command, GripperCommand(action="close", force_n=40.0),
                             GripperResult, timeout_s=30)
    finally:
        client.close()
    assert result.ok and result.object_detected
    assert result.width_m == pytest.approx(0.040, abs=OPEN_M / 255)


def test_a_move_that_never_settles_is_a_one_line_error(urcap):
    g = backend(urcap)
    urcap._step = lambda: None  # the fingers never move
    with pytest.raises(BackendError, match=r"the move did not finish within 0.05 s"):
        g.drive(0.0, 40.0, settle_s=0.05)
    g.close()
