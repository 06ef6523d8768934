"""``orbbec``: an Orbbec depth camera (Femto, Astra, Gemini) through pyorbbecsdk
(``pip install 'zgrasp[orbbec]'``). Same contract as ``realsense``: raw Y16 depth, the frame's
depth scale (mm per count) and the depth profile's intrinsics; zgrasp's own filters and
deprojection into the depth optical frame.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.backends import BackendError, import_sdk
from zgrasp.common.messages.sensing import CameraIntrinsics
from zgrasp.common.transport import RemoteError
from zgrasp.services.camera.backends.base import CameraContext, CameraFrame
from zgrasp.services.camera.backends.realsense import pick_serial
from zgrasp.services.camera.depth import DepthFilters, DepthPipeline

_MM = 0.001


class OrbbecConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", coerce_numbers_to_str=True)

    serial: str = Field("", description="device serial number; empty = the only connected device")
    width_px: int = Field(640, gt=0)
    height_px: int = Field(576, gt=0)
    rate_hz: int = Field(30, gt=0)
    frame_timeout_s: float = Field(5.0, gt=0)
    filters: DepthFilters = Field(default_factory=DepthFilters)


class OrbbecCamera:
    Config = OrbbecConfig

    def __init__(self, config: OrbbecConfig, context: CameraContext | None = None):
        ob = import_sdk("pyorbbecsdk", "orbbec", "orbbec")
        self.config = config
        devices = ob.Context().query_devices()
        serials = [devices.get_device_by_index(k).get_device_info().get_serial_number()
                   for k in range(devices.get_count())]
        serial = pick_serial(serials, config.serial, "Orbbec")
        device = devices.get_device_by_serial_number(serial)
        self.pipeline = ob.Pipeline(device)
        try:
            profiles = self.pipeline.get_stream_profile_list(ob.OBSensorType.DEPTH_SENSOR)
            profile = profiles.get_video_stream_profile(config.width_px, config.height_px, ob.OBFormat.Y16, config.rate_hz)
            cfg = ob.Config()
            cfg.enable_stream(profile)
            self.pipeline.start(cfg)
        except ob.OBError as e:
            raise BackendError(f"Orbbec {serial}: cannot start {config.width_px}x{config.height_px} "
                               f"@ {config.rate_hz} Hz Y16 depth: {e}") from None
        i = profile.get_intrinsic()
        self.intrinsics = CameraIntrinsics(width_px=i.width, height_px=i.height, fx=i.fx, fy=i.fy, cx=i.cx, cy=i.cy,
                                           depth_scale_m=_MM)
        self.model = f"orbbec {device.get_device_info().get_name()} {serial}"
        self.depth = DepthPipeline(config.filters)

    def capture(self, seq: int) -> CameraFrame:
        import numpy as np

        frames = self.pipeline.wait_for_frames(int(self.config.frame_timeout_s * 1000))
        depth = frames.get_depth_frame() if frames is not None else None
        if depth is None:
            raise RemoteError("no_frame", f"{self.model}: no depth frame within {self.config.frame_timeout_s} s")
        raw = np.frombuffer(depth.get_data(), np.uint16).reshape(depth.get_height(), depth.get_width())
        intrinsics = self.intrinsics.model_copy(update={"depth_scale_m": depth.get_depth_scale() * _MM})
        points, intrinsics = self.depth(raw, intrinsics)
        return CameraFrame(points, depth.get_timestamp() / 1000.0, intrinsics, self.model)

    def close(self) -> None:
        self.pipeline.stop()
