"""Gripper service parameters."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from zgrasp.common.backends import fold_dotted_keys


class GripperParams(BaseModel):
    """Open/close behaviour and object detection from the final width."""

    model_config = ConfigDict(extra="forbid")

    backend: str = Field("sim", description="sim | robotiq_2f85 (services/gripper/backends.py)")
    backends: dict[str, dict[str, Any]] = Field(default_factory=dict, description="[backends.<name>] sections")
    default_force_n: float = Field(40.0, gt=0, description="closing force when a command gives none")
    open_force_n: float = Field(20.0, gt=0, description="force used to open")
    min_object_width_m: float = Field(0.004, ge=0, description="a closed width above this means an object is between the pads")
    settle_s: float = Field(1.0, gt=0, description="time the drive gets to reach its target")
    command_timeout_s: float = Field(20.0, gt=0)
    state_publish_hz: float = Field(10.0, gt=0)

    _fold = model_validator(mode="before")(fold_dotted_keys)
