"""Camera service parameters."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class CameraParams(BaseModel):
    """How the camera service captures and stamps point clouds."""

    model_config = ConfigDict(extra="forbid")

    backend: str = Field("sim", description="sim | replay (a real sensor backend sits beside them)")
    replay_path: str = Field("", description="replay backend: an .npz cloud file or a folder of them")
    frame_timeout_s: float = Field(10.0, gt=0, description="how long to wait for the hardware's depth frame")
    joint_state_timeout_s: float = Field(5.0, gt=0, description="how long to wait for joint states to stamp a cloud")
    log_max_points: int = Field(60000, gt=0, description="cloud points logged to Rerun per capture (subsampled)")
