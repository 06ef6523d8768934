"""What an arm backend is built from (the contract itself is ``services/arm/backend.py: ArmBackend``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from zgrasp.common.robot_model import RobotModel
from zgrasp.services.arm.params import ArmParams


@dataclass(frozen=True)
class ArmContext:
    """The service's Zenoh session and keys (sim backend), its parameters and the robot model."""

    session: Any
    keys: Any
    params: ArmParams
    model: RobotModel
