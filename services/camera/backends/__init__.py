"""Camera backends, one module each; chosen by ``backend = "…"`` in ``config/camera.toml``.

Adding a sensor: a module with a class that has a pydantic ``Config`` and ``capture(seq) ->
CameraFrame`` (see ``base.py`` and docs/backends.md), and one line here.
"""

from zgrasp.common.backends import BackendError, BackendRegistry
from zgrasp.services.camera.backends.base import CameraBackend, CameraContext, CameraFrame

CAMERA_BACKENDS = BackendRegistry("camera", {
    "sim": "zgrasp.services.camera.backends.sim:SimCamera",
    "replay": "zgrasp.services.camera.backends.replay:ReplayCamera",
    "realsense": "zgrasp.services.camera.backends.realsense:RealSenseCamera",
    "orbbec": "zgrasp.services.camera.backends.orbbec:OrbbecCamera",
})

__all__ = ["CAMERA_BACKENDS", "BackendError", "CameraBackend", "CameraContext", "CameraFrame"]
