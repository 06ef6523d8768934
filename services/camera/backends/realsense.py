"""``realsense``: an Intel RealSense depth camera through pyrealsense2 (``pip install 'zgrasp[realsense]'``).

The SDK gives raw z16 depth, the device's depth scale and the intrinsics of the stream (of the
colour stream when ``align_to_color``: depth is then re-projected into the colour camera and the
cloud is in the colour optical frame). Filtering and deprojection are zgrasp's own
(``services/camera/depth.py``), the same for every sensor.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.backends import BackendError, import_sdk
from zgrasp.common.messages.sensing import CameraIntrinsics
from zgrasp.common.transport import RemoteError
from zgrasp.services.camera.backends.base import CameraContext, CameraFrame
from zgrasp.services.camera.depth import DepthFilters, DepthPipeline


class RealSenseConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", coerce_numbers_to_str=True)

    serial: str = Field("", description="device serial number; empty = the only connected device")
    width_px: int = Field(640, gt=0)
    height_px: int = Field(480, gt=0)
    rate_hz: int = Field(30, gt=0)
    align_to_color: bool = Field(False, description="deproject in the colour camera's optical frame")
    frame_timeout_s: float = Field(5.0, gt=0)
    filters: DepthFilters = Field(default_factory=DepthFilters)


class RealSenseCamera:
    Config = RealSenseConfig

    def __init__(self, config: RealSenseConfig, context: CameraContext | None = None):
        rs = import_sdk("pyrealsense2", "realsense", "realsense")
        self.rs, self.config = rs, config
        serial = pick_serial([d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()],
                             config.serial, "RealSense")
        cfg = rs.config()
        cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.depth, config.width_px, config.height_px, rs.format.z16, config.rate_hz)
        if config.align_to_color:
            cfg.enable_stream(rs.stream.color, config.width_px, config.height_px, rs.format.rgb8, config.rate_hz)
        self.pipeline = rs.pipeline()
        try:
            profile = self.pipeline.start(cfg)
        except RuntimeError as e:
            raise BackendError(f"RealSense {serial}: cannot start {config.width_px}x{config.height_px} "
                               f"@ {config.rate_hz} Hz depth: {e}") from None
        scale = profile.get_device().first_depth_sensor().get_depth_scale()
        stream = rs.stream.color if config.align_to_color else rs.stream.depth
        i = profile.get_stream(stream).as_video_stream_profile().get_intrinsics()
        self.intrinsics = CameraIntrinsics(width_px=i.width, height_px=i.height, fx=i.fx, fy=i.fy, cx=i.ppx, cy=i.ppy,
                                           depth_scale_m=scale, distortion_coeffs=list(i.coeffs))
        self.align = rs.align(rs.stream.color) if config.align_to_color else None
        self.model = f"realsense {profile.get_device().get_info(rs.camera_info.name)} {serial}"
        self.depth = DepthPipeline(config.filters)

    def capture(self, seq: int) -> CameraFrame:
        import numpy as np

        try:
            frames = self.pipeline.wait_for_frames(int(self.config.frame_timeout_s * 1000))
        except RuntimeError as e:  # the SDK's timeout, or the camera unplugged
            raise RemoteError("no_frame", f"{self.model}: no depth frame within {self.config.frame_timeout_s} s: {e}") from None
        if self.align is not None:
            frames = self.align.process(frames)
        depth = frames.get_depth_frame()
        points, intrinsics = self.depth(np.asanyarray(depth.get_data()), self.intrinsics)
        return CameraFrame(points, depth.get_timestamp() / 1000.0, intrinsics, self.model)

    def close(self) -> None:
        self.pipeline.stop()


def pick_serial(connected: list[str], wanted: str, vendor: str) -> str:
    """The serial to open: ``wanted`` if connected, else the only device; BackendError naming what is missing."""
    if wanted:
        if wanted not in connected:
            seen = ", ".join(connected) or "none"
            raise BackendError(f"no {vendor} camera with serial {wanted} connected (connected: {seen})")
        return wanted
    if len(connected) != 1:
        raise BackendError(f"no {vendor} camera connected" if not connected else
                           f"{len(connected)} {vendor} cameras connected ({', '.join(connected)}): set the serial")
    return connected[0]
