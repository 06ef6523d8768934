"""Camera backends behind one small interface: each returns a cloud in the sensor optical frame.

``SimCamera`` asks the sim's hardware key for a depth frame; ``ReplayCamera`` plays recorded
``.npz`` clouds. A real sensor backend (e.g. a RealSense driver) implements the same two calls.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import zenoh

from common.keys import Keys
from common.messages import DepthFrame, FrameRequest
from common.transport import request


class CameraBackend(Protocol):
    """A depth sensor: ``capture`` returns (points (H, W, 3) float32 in metres, NaN = no return, stamp s)."""

    def capture(self, seq: int) -> tuple[np.ndarray, float]: ...

    def close(self) -> None: ...


def depth_to_points(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Back-project a depth image (m along optical z) to (H, W, 3) optical-frame points; NaN stays NaN."""
    h, w = depth.shape
    u = (np.arange(w, dtype=np.float32) - np.float32(cx)) / np.float32(fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(cy)) / np.float32(fy)
    z = depth.astype(np.float32, copy=False)
    return np.stack([z * u[None, :], z * v[:, None], z], axis=-1)


class SimCamera:
    """The sim's wrist depth camera, over its hardware key ``…/sim/depth``."""

    def __init__(self, session: zenoh.Session, keys: Keys, timeout_s: float):
        self._session, self._key, self._timeout_s = session, keys.sim("depth"), timeout_s

    def capture(self, seq: int) -> tuple[np.ndarray, float]:
        frame = request(self._session, self._key, FrameRequest(seq=seq), DepthFrame, timeout_s=self._timeout_s)
        return depth_to_points(frame.depth, frame.fx, frame.fy, frame.cx, frame.cy), frame.stamp

    def close(self) -> None:
        pass


class ReplayCamera:
    """Plays ``points`` from recorded ``.npz`` clouds (one file, or a folder in name order), looping."""

    def __init__(self, path: str | Path):
        path = Path(path)
        self._files = sorted(path.glob("*.npz")) if path.is_dir() else [path]
        if not self._files or not self._files[0].exists():
            raise FileNotFoundError(f"replay camera: no .npz cloud at {path}")
        self._next = 0

    def capture(self, seq: int) -> tuple[np.ndarray, float]:
        f = self._files[self._next % len(self._files)]
        self._next += 1
        with np.load(f) as data:
            return np.asarray(data["points"], dtype=np.float32), 0.0

    def close(self) -> None:
        pass
