"""The Robotiq 2F-85 backend against a loopback TCP server that speaks the URCap's ASCII protocol
(the test's stand-in for the gripper: its fingers close at a set rate and stop on an object)."""

import socket
import threading
from types import SimpleNamespace

import pytest

from services.camera.backends.registry import BackendError
from services.gripper.robotiq_2f85 import (
    Robotiq2F85,
    Robotiq2F85Config,
    count_to_width,
    width_to_count,
)

OPEN_M = 0.085


class FakeURCap:
    """Position 0 = open (85 mm), 255 = closed; an object of ``object_m`` stops the fingers."""

    def __init__(self, object_m: float | None):
        self.vars = {"ACT": 0, "STA": 0, "GTO": 0, "POS": 0, "SPE": 0, "FOR": 0, "OBJ": 3, "FLT": 0}
        self.target, self.now, self.object_m, self.log = 0, 0, object_m, []
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        conn, _ = self.server.accept()
        with conn, conn.makefile("rwb") as f:
            for raw in f:
                f.write((self._answer(raw.decode().split()) + "\n").encode())
                f.flush()

    def _answer(self, words):
        self.log.append(" ".join(words))
        if words[0] == "SET" and len(words) == 3 and words[1] in self.vars:
            self.vars[words[1]] = int(words[2])
            if words[1] == "ACT":
                self.vars["STA"] = 3
            if words[1] == "POS":
                self.target = int(words[2])
            if words[1] == "GTO":
                self.vars["OBJ"] = 0
            return "ack"
        if words[0] == "GET" and words[1] in self.vars:
            if words[1] == "OBJ":
                self._step()
            value = self.now if words[1] == "POS" else self.vars[words[1]]  # where the fingers are
            return f"{words[1]} {value}"
        return "?"

    def _step(self):  # each status read moves the fingers 40 counts towards the target
        if self.vars["OBJ"] != 0:
            return
        pos, tgt = self.now, self.target
        new = min(tgt, pos + 40) if tgt > pos else max(tgt, pos - 40)
        blocked = self.object_m is not None and tgt > pos and (255 - new) / 255 * OPEN_M < self.object_m
        if blocked:
            new = round(255 - self.object_m / OPEN_M * 255)
        self.now = new
        if blocked:
            self.vars["OBJ"] = 2
        elif new == tgt:
            self.vars["OBJ"] = 3

    def close(self):
        self.server.close()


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


def test_a_move_that_never_settles_is_a_one_line_error(urcap):
    g = backend(urcap)
    urcap._step = lambda: None  # the fingers never move
    with pytest.raises(BackendError, match=r"the move did not finish within 0.05 s"):
        g.drive(0.0, 40.0, settle_s=0.05)
    g.close()
