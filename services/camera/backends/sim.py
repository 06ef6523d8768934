"""``sim``: the simulator's wrist depth camera over its hardware key ``…/sim/depth``."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from zgrasp.common.messages import DepthFrame, FrameRequest
from zgrasp.common.messages.sensing import CameraIntrinsics
from zgrasp.common.transport import request
from zgrasp.services.camera.backends.base import CameraContext, CameraFrame
from zgrasp.services.camera.depth import depth_to_points


class SimCamera:
    """Asks the sim for a depth frame (metres, NaN = no return) and back-projects it."""

    class Config(BaseModel):
        model_config = ConfigDict(extra="forbid")

    def __init__(self, config: Config, context: CameraContext):
        self._session, self._key, self._timeout_s = context.session, context.keys.sim("depth"), context.frame_timeout_s

    def capture(self, seq: int) -> CameraFrame:
        f = request(self._session, self._key, FrameRequest(seq=seq), DepthFrame, timeout_s=self._timeout_s)
        h, w = f.depth.shape
        intrinsics = CameraIntrinsics(width_px=w, height_px=h, fx=f.fx, fy=f.fy, cx=f.cx, cy=f.cy)
        return CameraFrame(depth_to_points(f.depth, f.fx, f.fy, f.cx, f.cy), f.stamp, intrinsics, "sim")

    def close(self) -> None:
        pass
