"""The camera backend contract: ``capture(seq) -> CameraFrame`` and ``close()``.

A backend module holds one class with a pydantic ``Config`` (its section ``[backends.<name>]``
of ``config/camera.toml``), built as ``Backend(config, context)``; it opens its device in
``__init__`` and raises :class:`BackendError` (one line: what is missing) when it cannot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from zgrasp.common.messages.sensing import CameraIntrinsics


@dataclass
class CameraFrame:
    """One capture: points (H, W, 3) or (N, 3) float32 in the sensor optical frame (m, NaN = no
    return), the stamp (s), and what the backend knows of where it came from.

    ``T_world_sensor`` is set only by backends that know the pose themselves (a recording with
    TF); otherwise the service stamps the cloud by forward kinematics of the arm's joints.
    """

    points: np.ndarray
    stamp: float
    intrinsics: CameraIntrinsics | None = None
    sensor_model: str = ""
    T_world_sensor: np.ndarray | None = None


@dataclass(frozen=True)
class CameraContext:
    """What a backend may use from the service: its Zenoh session and keys (the sim backend)."""

    session: Any
    keys: Any
    frame_timeout_s: float


class CameraBackend(Protocol):
    def capture(self, seq: int) -> CameraFrame: ...

    def close(self) -> None: ...
