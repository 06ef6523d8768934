"""Gripper backends as plug-ins, chosen by ``backend = "…"`` (``--set backend=robotiq_2f85``).

Each backend is a class with a pydantic ``Config`` (its ``[backends.<name>]`` section), built as
``Backend(config, context)``, with ``drive(width_m, force_n, settle_s) -> GripperState``:
go to a width at a force limit and reply with the state it settled in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict

from zgrasp.common.backends import BackendRegistry
from zgrasp.common.messages import GripperDrive, GripperState
from zgrasp.common.transport import request

GRIPPER_BACKENDS = BackendRegistry("gripper", {
    "sim": "zgrasp.services.gripper.backends:SimGripper",
    "robotiq_2f85": "zgrasp.services.gripper.robotiq_2f85:Robotiq2F85",
})


class GripperBackend(Protocol):
    """A parallel-jaw gripper: drive to a width at a force limit, reply with the state it settled in."""

    def drive(self, width_m: float, force_n: float, settle_s: float) -> GripperState: ...


@dataclass(frozen=True)
class GripperContext:
    """What a backend may use: the service's Zenoh session and keys, the command timeout, the spec."""

    session: Any
    keys: Any
    timeout_s: float
    spec: Any


class SimGripper:
    """The sim's gripper over its hardware key ``…/sim/gripper/drive``."""

    class Config(BaseModel):
        model_config = ConfigDict(extra="forbid")

    def __init__(self, config: Config, context: GripperContext):
        self._session, self._keys, self._timeout_s = context.session, context.keys, context.timeout_s

    def drive(self, width_m: float, force_n: float, settle_s: float) -> GripperState:
        msg = GripperDrive(width_m=width_m, force_n=force_n, settle_s=settle_s)
        return request(self._session, self._keys.sim("gripper/drive"), msg, GripperState, timeout_s=self._timeout_s)
