"""Steps F and G of the paper: force balance on XOY (fitted side lines) and on XOZ (mean depth).

F: a rectangle of hand width slides along Y over the graspable zone (Fig. 6(a)); on each side the
crossings inside it are fitted by a line x = k y + b (eq. (3) with x and y swapped: the sides run
along Y, where y = k x + b has no finite slope); the XOY coefficient delta is the angle between
the two lines and the best rectangle minimises it. All rectangles are fitted at once from running
sums, giving the whole search curve (Fig. 5).

G: in the best rectangle the object points within a band of each fitted line are that side's
boundary points (Fig. 8); Z1, Z2 are their average z and the grasp is balanced on XOZ when
|Z1 - Z2| < Zdif_max. The average is the median, so a few stray points cannot move it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.services.planner.arrays import median
from zgrasp.services.planner.zone import Zone


@dataclass(frozen=True)
class SearchCurve:
    """Every rectangle of step F: first scan line, centre y (m), side lines x = k y + b, delta (rad)."""

    start: np.ndarray          # (R,) index of the rectangle's first scan line
    lines_per_rectangle: int
    y_centre: np.ndarray
    k_left: np.ndarray
    b_left: np.ndarray
    k_right: np.ndarray
    b_right: np.ndarray
    delta: np.ndarray          # angle between the two fitted lines (rad); the paper's XOY value

    def __len__(self) -> int:
        return len(self.start)

    def side_angle(self, i: int) -> float:
        """Mean direction of the two sides of rectangle ``i``, from +Y toward +X (rad)."""
        return 0.5 * float(np.arctan(self.k_left[i]) + np.arctan(self.k_right[i]))

    def x_left(self, i: int, y: np.ndarray | float) -> np.ndarray:
        """Left fitted line of rectangle ``i`` at ``y``."""
        return self.k_left[i] * y + self.b_left[i]

    def x_right(self, i: int, y: np.ndarray | float) -> np.ndarray:
        """Right fitted line of rectangle ``i`` at ``y``."""
        return self.k_right[i] * y + self.b_right[i]


@dataclass(frozen=True)
class XozBalance:
    """Step G for one rectangle: boundary points (object frame) of each side and Z1, Z2 (m)."""

    left_points: np.ndarray
    right_points: np.ndarray
    z1: float
    z2: float

    @property
    def diff(self) -> float:
        """|Z1 - Z2| (m); inf when a side has no boundary point."""
        return abs(self.z1 - self.z2) if np.isfinite(self.z1 + self.z2) else np.inf

    @property
    def contact_z(self) -> float:
        """Depth of the contact line, the mean of Z1 and Z2 (m, object frame)."""
        return 0.5 * (self.z1 + self.z2)


def lines_per_rectangle(hand_width_m: float, step_m: float) -> int:
    """Scan lines inside one rectangle of hand width (both ends included)."""
    return int(np.floor(hand_width_m / step_m + 1e-9)) + 1


def window_sums(values: np.ndarray, length: int) -> np.ndarray:
    """Sums of every run of ``length`` consecutive entries (R = len - length + 1 of them)."""
    c = np.concatenate([[0.0], np.cumsum(values)])
    return c[length:] - c[:-length]


def fit_lines(y: np.ndarray, x: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares x = k y + b over every window of ``length`` points (eq. (3), x on y)."""
    n = float(length)
    sy, sx = window_sums(y, length), window_sums(x, length)
    syy, sxy = window_sums(y * y, length), window_sums(x * y, length)
    denominator = n * syy - sy * sy
    k = (n * sxy - sx * sy) / denominator
    return k, (sx - k * sy) / n


def angle_between_lines(k1: np.ndarray, k2: np.ndarray) -> np.ndarray:
    """Angle (rad, in [0, pi/2]) between lines x = k1 y + b1 and x = k2 y + b2."""
    d = np.abs(np.arctan(k1) - np.arctan(k2))
    return np.minimum(d, np.pi - d)


def force_balance_xoy(zone: Zone, hand_width_m: float, step_m: float) -> SearchCurve:
    """Step F: slide the hand rectangle from the zone's ymin to ymax - w_hand; delta per rectangle.

    A rectangle counts only when every scan line inside it is graspable (the hand fits there).
    """
    length = lines_per_rectangle(hand_width_m, step_m)
    if len(zone.y) < length:
        empty = np.zeros(0)
        return SearchCurve(np.zeros(0, np.int64), length, empty, empty, empty, empty, empty, empty)
    ok = zone.graspable.astype(float)
    full = np.flatnonzero(window_sums(ok, length) >= length - 0.5)
    y_centre = zone.y - zone.y.mean()  # centred for well-conditioned sums
    left = np.where(zone.graspable, zone.left, 0.0)
    right = np.where(zone.graspable, zone.right, 0.0)
    kl, bl = fit_lines(y_centre, left, length)
    kr, br = fit_lines(y_centre, right, length)
    shift = zone.y.mean()
    bl, br = bl - kl * shift, br - kr * shift  # back to uncentred y
    mid = window_sums(zone.y, length) / length
    return SearchCurve(full, length, mid[full], kl[full], bl[full], kr[full], br[full],
                       angle_between_lines(kl[full], kr[full]))


def rank_rectangles(curve: SearchCurve, tie_rad: float, limit: int) -> np.ndarray:
    """Rectangles in the order they are tried: least delta first; those within ``tie_rad`` of the
    best are equally balanced and go nearest the object centre (y = 0) first."""
    if len(curve) == 0:
        return np.zeros(0, np.int64)
    tied = curve.delta <= curve.delta.min() + tie_rad
    key = np.where(tied, -1.0, curve.delta)
    order = np.lexsort((np.abs(curve.y_centre), key))
    return order[:limit]


def rectangle_span(curve: SearchCurve, i: int, step_m: float) -> tuple[float, float]:
    """Y extent (m) of rectangle ``i``: its first and last scan line."""
    half = 0.5 * (curve.lines_per_rectangle - 1) * step_m
    return float(curve.y_centre[i] - half), float(curve.y_centre[i] + half)


def force_balance_xoz(points_object: np.ndarray, curve: SearchCurve, i: int, step_m: float,
                      band_m: float) -> XozBalance:
    """Step G: boundary points of each grasped side of rectangle ``i`` and their median z, Z1 and Z2 (m)."""
    y0, y1 = rectangle_span(curve, i, step_m)
    y = points_object[:, 1]
    inside = points_object[(y >= y0) & (y <= y1)]
    xl, xr = curve.x_left(i, inside[:, 1]), curve.x_right(i, inside[:, 1])
    left = inside[inside[:, 0] <= xl + band_m]
    right = inside[inside[:, 0] >= xr - band_m]
    return XozBalance(left, right, median(left[:, 2]), median(right[:, 2]))   # NaN for a side with no point
