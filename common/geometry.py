"""SE(3) helpers and the paper's eq. (4) rotation about an axis. Metres and radians."""

from __future__ import annotations

import math

import numpy as np

RIGID_TOLERANCE = 1e-4


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a 3-vector translation (m)."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to ``(N, 3)`` points."""
    return points @ T[:3, :3].T + T[:3, 3]


LAST_ROW = (0.0, 0.0, 0.0, 1.0)
LAST_ROW_LIST = list(LAST_ROW)


def _near(a: float, b: float) -> bool:
    """``np.isclose(a, b, atol=RIGID_TOLERANCE)`` (its default rtol) on two floats."""
    return abs(a - b) <= RIGID_TOLERANCE + 1e-5 * abs(b)


def rigid_transform_error(T: np.ndarray) -> str | None:
    """Why ``T`` is not a rigid 4x4 transform, or None when it is.

    On the 16 entries as Python floats: every pose of every message is checked, several times on
    its way (a plan's reply has six), and numpy's per-call set-up costs four times more."""
    T = np.asarray(T)
    if T.shape != (4, 4):
        return f"pose must be 4x4, got shape {T.shape}"
    return rigid_rows_error(T.tolist())


def rigid_rows_error(rows: list[list[float]]) -> str | None:
    """:func:`rigid_transform_error` of a pose already given as 4 rows of 4 Python floats (a
    message's field as it arrives: no array made and unmade). Each closeness test is
    :func:`_near`'s, written out: this runs on every pose of every message."""
    r0, r1, r2, r3 = rows
    if not all(map(math.isfinite, r0 + r1 + r2 + r3)):
        return "pose has NaN or infinite entries"
    if r3 != LAST_ROW_LIST and not all(map(_near, r3, LAST_ROW)):
        return f"pose last row must be [0, 0, 0, 1], got {r3}"
    a, b, c = r0[0], r0[1], r0[2]
    d, e, f = r1[0], r1[1], r1[2]
    g, h, i = r2[0], r2[1], r2[2]
    unit, zero = RIGID_TOLERANCE + 1e-5, RIGID_TOLERANCE   # _near(x, 1.0) and _near(x, 0.0)
    if (abs(a * a + d * d + g * g - 1.0) > unit or abs(b * b + e * e + h * h - 1.0) > unit
            or abs(c * c + f * f + i * i - 1.0) > unit or abs(a * b + d * e + g * h) > zero
            or abs(a * c + d * f + g * i) > zero or abs(b * c + e * f + h * i) > zero):
        return "pose rotation is not orthonormal"
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        return "pose rotation is a reflection (determinant -1)"
    return None


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Eq. (4): rotation matrix about the unit vector ``axis`` = (x, y, z) by ``angle_rad``.

    With c = cos(beta), s = sin(beta), entries as printed in the paper, e.g. R[0, 0] = x^2 (1-c) + c.
    """
    x, y, z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    C = 1.0 - c
    return np.array([
        [x * x * C + c, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, y * y * C + c, y * z * C - x * s],
        [x * z * C - y * s, y * z * C + x * s, z * z * C + c],
    ])


def rotate_point_about_line(point: np.ndarray, origin: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Eq. (4) applied about a line through ``origin``: Pt = R (Pi - origin) + origin."""
    R = rotation_about_axis(axis, angle_rad)
    return R @ (np.asarray(point, float) - origin) + origin


def look_at(eye: np.ndarray, target: np.ndarray, up_hint: np.ndarray) -> np.ndarray:
    """Pose of an optical frame (z forward, x right, y down) at ``eye`` looking at ``target``.

    ``up_hint`` is the world direction that should appear up in the image (-y of the frame).
    """
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    up = np.asarray(up_hint, float)
    y = -(up - np.dot(up, z) * z)
    if np.linalg.norm(y) < 1e-9:
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        y = -(helper - np.dot(helper, z) * z)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return make_transform(np.column_stack([x, y, z]), eye)


def point_segment_distance(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distances from points ``P`` (M, D) to segments ``A``-``B`` (..., D), in any dimension D: shape (..., M)."""
    d = B - A
    dd = np.maximum(np.einsum("...i,...i", d, d), 1e-12)
    rel = P - A[..., None, :]
    t = np.clip(np.einsum("...mi,...i->...m", rel, d) / dd[..., None], 0.0, 1.0)
    closest = A[..., None, :] + t[..., None] * d[..., None, :]
    return np.linalg.norm(P - closest, axis=-1)
