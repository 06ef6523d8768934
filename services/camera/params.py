"""Camera service parameters (``config/camera.toml``)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from zgrasp.common.backends import fold_dotted_keys


class CameraParams(BaseModel):
    """How the camera service captures and stamps point clouds.

    ``backends`` holds one section per backend (``[backends.realsense]`` in TOML, or
    ``--set backends.realsense.serial=123``), validated by that backend's own ``Config`` when it
    is the one chosen.
    """

    model_config = ConfigDict(extra="forbid")

    backend: str = Field("sim", description="sim | replay | realsense | orbbec (services/camera/backends/)")
    backends: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per-backend sections")
    frame_timeout_s: float = Field(10.0, gt=0, description="how long to wait for the hardware's depth frame")
    joint_state_timeout_s: float = Field(5.0, gt=0, description="how long to wait for joint states to stamp a cloud")
    log_max_points: int = Field(60000, gt=0, description="cloud points logged to Rerun per capture (subsampled)")

    _fold = model_validator(mode="before")(fold_dotted_keys)
