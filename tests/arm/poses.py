"""Target poses the arm tests share."""

import numpy as np


def tcp_down(x, y, z, yaw=0.0):
    """A TCP pose at (x, y, z) approaching straight down (z = -world z), turned ``yaw`` about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T
