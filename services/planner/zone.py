"""Step E of the paper: scan lines y = ymin + n dy (eq. (2)) and the graspable zone.

Each scan line is parallel to X; of its crossings with the concave hull only the leftmost and
rightmost are kept (paper's Fig. 4), and the pair joins the graspable zone when their distance is
within the grasping range (Fig. 2(g), (h)). All lines and all contour edges are crossed in one
vectorised pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Zone:
    """Scan lines (y, m), their leftmost / rightmost crossings x (NaN: fewer than two) and the zone mask."""

    y: np.ndarray
    left: np.ndarray
    right: np.ndarray
    graspable: np.ndarray

    @property
    def width(self) -> np.ndarray:
        """Distance between the kept crossings of each line (m; NaN where the line misses the contour)."""
        return self.right - self.left


def scan_lines(y_min: float, y_max: float, step_m: float) -> np.ndarray:
    """Eq. (2): y_n = ymin + n * dy for every n with y_n <= ymax."""
    count = int(np.floor((y_max - y_min) / step_m + 1e-9)) + 1
    return y_min + step_m * np.arange(count)


def extreme_crossings(segments: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leftmost and rightmost x where each line y = const crosses the segments ``(E, 2, 2)``.

    A segment is crossed when its end points straddle the line (half-open, so a shared vertex
    counts once); lines with fewer than two crossings get NaN.
    """
    a, b = segments[:, 0], segments[:, 1]
    ya, yb = a[:, 1][None, :], b[:, 1][None, :]
    line = y[:, None]
    crosses = (ya <= line) & (line < yb) | (yb <= line) & (line < ya)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (line - ya) / (yb - ya)
    x = a[:, 0][None, :] + t * (b[:, 0] - a[:, 0])[None, :]
    left = np.where(crosses, x, np.inf).min(axis=1)
    right = np.where(crosses, x, -np.inf).max(axis=1)
    enough = np.count_nonzero(crosses, axis=1) >= 2
    return np.where(enough, left, np.nan), np.where(enough, right, np.nan)


def graspable_zone(segments: np.ndarray, step_m: float, max_width_m: float) -> Zone:
    """Step E: scan the contour from its ymin and keep the lines narrower than ``max_width_m``."""
    if len(segments) == 0:
        empty = np.zeros(0)
        return Zone(empty, empty, empty, np.zeros(0, bool))
    y = scan_lines(float(segments[..., 1].min()), float(segments[..., 1].max()), step_m)
    left, right = extreme_crossings(segments, y)
    with np.errstate(invalid="ignore"):
        graspable = (right - left) <= max_width_m
    return Zone(y, left, right, graspable)
