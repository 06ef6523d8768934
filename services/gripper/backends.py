"""Gripper backends behind one interface; ``SimGripper`` drives the sim's hardware key."""

from __future__ import annotations

from typing import Protocol

import zenoh

from common.keys import Keys
from common.messages import GripperDrive, GripperState
from common.transport import request


class GripperBackend(Protocol):
    """A parallel-jaw gripper: drive to a width at a force limit, reply with the state it settled in."""

    def drive(self, width_m: float, force_n: float, settle_s: float) -> GripperState: ...


class SimGripper:
    """The sim's gripper over its hardware key ``…/sim/gripper/drive``."""

    def __init__(self, session: zenoh.Session, keys: Keys, timeout_s: float):
        self._session, self._keys, self._timeout_s = session, keys, timeout_s

    def drive(self, width_m: float, force_n: float, settle_s: float) -> GripperState:
        msg = GripperDrive(width_m=width_m, force_n=force_n, settle_s=settle_s)
        return request(self._session, self._keys.sim("gripper/drive"), msg, GripperState, timeout_s=self._timeout_s)
