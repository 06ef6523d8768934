"""``robotiq_2f85``: a Robotiq 2F-85 through its URCap's socket on the UR controller (TCP port
63352), in the URCap's ASCII protocol: ``SET <VAR> <value>`` -> ``ack``, ``GET <VAR>`` ->
``<VAR> <value>``. Variables used: ``ACT`` (activate), ``STA`` (3 = active), ``GTO`` (go to),
``POS`` / ``SPE`` / ``FOR`` (0..255 position, speed, force), ``OBJ`` (0 moving, 1 stopped on an
object while opening, 2 stopped on an object while closing, 3 at the requested position),
``FLT`` (fault code, 0 = none).

Position counts map linearly to the opening between ``open_count`` (fully open,
``max_opening_m`` of ``config/gripper_spec.toml``) and ``closed_count`` (0 m); force counts map
linearly to ``min_force_n`` .. ``max_force_n``.
"""

from __future__ import annotations

import socket
import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.backends import BackendError
from zgrasp.common.messages import GripperState

_COUNT_MAX = 255
_ACTIVE = 3
_MOVING = 0
_ON_OBJECT = (1, 2)


class Robotiq2F85Config(BaseModel):
    model_config = ConfigDict(extra="forbid")

    host: str = Field("", description="the UR controller running the Robotiq URCap (required)")
    port: int = Field(63352, gt=0, lt=65536)
    socket_timeout_s: float = Field(2.0, gt=0)
    activation_timeout_s: float = Field(10.0, gt=0)
    poll_period_s: float = Field(0.02, gt=0, description="how often a move's status is read")
    open_count: int = Field(0, ge=0, le=255, description="position count of the fully open hand")
    closed_count: int = Field(255, ge=0, le=255, description="position count of the closed hand (0 m)")
    min_force_n: float = Field(20.0, ge=0, description="force at count 0")
    max_force_n: float = Field(235.0, gt=0, description="force at count 255")
    speed_count: int = Field(255, ge=0, le=255)


def width_to_count(width_m: float, max_opening_m: float, open_count: int, closed_count: int) -> int:
    """Position count for an opening (clipped to the hand's range)."""
    f = float(np.clip(width_m / max_opening_m, 0.0, 1.0))
    return round(closed_count + f * (open_count - closed_count))


def count_to_width(count: int, max_opening_m: float, open_count: int, closed_count: int) -> float:
    f = (count - closed_count) / (open_count - closed_count)
    return float(np.clip(f, 0.0, 1.0) * max_opening_m)


def force_to_count(force_n: float, min_force_n: float, max_force_n: float) -> int:
    f = float(np.clip((force_n - min_force_n) / (max_force_n - min_force_n), 0.0, 1.0))
    return round(f * _COUNT_MAX)


class URCapSocket:
    """One line per command, one line per reply, on a TCP connection to the URCap."""

    def __init__(self, host: str, port: int, timeout_s: float):
        self.where = f"{host}:{port}"
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as e:
            raise BackendError(f"no Robotiq URCap socket at {self.where}: {e.strerror or e}") from None
        self.reader = self.sock.makefile("rb")

    def ask(self, line: str) -> str:
        try:
            self.sock.sendall(line.encode() + b"\n")
            reply = self.reader.readline().decode(errors="replace").strip()
        except OSError as e:
            raise BackendError(f"Robotiq URCap socket at {self.where}: {e}") from None
        if not reply:
            raise BackendError(f"Robotiq URCap socket at {self.where} closed the connection")
        return reply

    def set(self, var: str, value: int) -> None:
        reply = self.ask(f"SET {var} {value}")
        if reply != "ack":
            raise BackendError(f"Robotiq refused SET {var} {value}: {reply!r}")

    def get(self, var: str) -> int:
        reply = self.ask(f"GET {var}")
        name, _, value = reply.partition(" ")
        if name != var or not value.strip().lstrip("-").isdigit():
            raise BackendError(f"Robotiq answered {reply!r} to GET {var}")
        return int(value)

    def close(self) -> None:
        self.reader.close()
        self.sock.close()


class Robotiq2F85:
    Config = Robotiq2F85Config

    def __init__(self, config: Robotiq2F85Config, context):
        if not config.host:
            raise BackendError("gripper backend 'robotiq_2f85' needs the controller address: set backends.robotiq_2f85.host")
        self.config, self.max_opening_m = config, context.spec.max_opening_m
        self.link = URCapSocket(config.host, config.port, config.socket_timeout_s)
        if self.link.get("STA") != _ACTIVE:
            self.link.set("ACT", 1)
            self._wait(lambda: self.link.get("STA") == _ACTIVE, config.activation_timeout_s, "activation")

    def drive(self, width_m: float, force_n: float, settle_s: float) -> GripperState:
        c = self.config
        self.link.set("SPE", c.speed_count)
        self.link.set("FOR", force_to_count(force_n, c.min_force_n, c.max_force_n))
        self.link.set("POS", width_to_count(width_m, self.max_opening_m, c.open_count, c.closed_count))
        self.link.set("GTO", 1)
        self._wait(lambda: self.link.get("OBJ") != _MOVING, settle_s, "the move")
        fault = self.link.get("FLT")
        if fault:
            raise BackendError(f"Robotiq fault {fault:02d}")
        obj = self.link.get("OBJ")
        width = count_to_width(self.link.get("POS"), self.max_opening_m, c.open_count, c.closed_count)
        return GripperState(width_m=width, force_n=force_n, object_detected=obj in _ON_OBJECT, stamp=time.time())

    def _wait(self, done, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                raise BackendError(f"Robotiq at {self.link.where}: {what} did not finish within {timeout_s} s")
            time.sleep(self.config.poll_period_s)

    def close(self) -> None:
        self.link.close()
