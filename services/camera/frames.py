"""Frame conventions of depth sensors.

zgrasp's sensor frame is the **optical frame** of the depth image: x right (image u), y down
(image v), z forward along the optical axis, metres. The RealSense and Orbbec SDKs deproject
into this same frame (``*_depth_optical_frame`` in their ROS drivers). ROS body frames
(``camera_link``, ``camera_depth_frame``: x forward, y left, z up, REP 103) are rotated from it.
"""

from __future__ import annotations

import numpy as np

# Columns: the optical frame's axes in the ROS body frame: x_opt = -y_body, y_opt = -z_body, z_opt = x_body.
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0],
                           [-1.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0]])


def body_to_optical(T_parent_body: np.ndarray) -> np.ndarray:
    """Pose of the optical frame at the same origin as a ROS body frame (x forward, z up)."""
    T = np.array(T_parent_body, float, copy=True)
    T[:3, :3] = T[:3, :3] @ R_BODY_OPTICAL
    return T


def pixel_ray(u: float, v: float, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Unit-depth ray (x, y, 1) of pixel (u, v) in the optical frame."""
    return np.array([(u - cx) / fx, (v - cy) / fy, 1.0])
