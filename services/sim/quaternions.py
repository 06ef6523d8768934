"""Poses as float64 scalars (position, unit quaternion w, x, y, z): the few operations a physics-rate
loop needs, without numpy's per-call cost on 3- and 4-vectors. No SAPIEN here."""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # w, x, y, z, unit


def quat_multiply(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def quat_conjugate(q: Quat) -> Quat:
    return q[0], -q[1], -q[2], -q[3]


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """``v`` rotated by ``q``: v + 2 w (u x v) + 2 u x (u x v), u the vector part."""
    w, x, y, z = q
    vx, vy, vz = v
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return vx + 2 * (w * cx + dx), vy + 2 * (w * cy + dy), vz + 2 * (w * cz + dz)


def relative_pose(a: tuple[Vec3, Quat], b: tuple[Vec3, Quat]) -> tuple[Vec3, Quat]:
    """Pose ``b`` in the frame of pose ``a`` (both in one frame)."""
    (pa, qa), (pb, qb) = a, b
    qa_inv = quat_conjugate(qa)
    return quat_rotate(qa_inv, (pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2])), quat_multiply(qa_inv, qb)


def pose_drift(a: tuple[Vec3, Quat], b: tuple[Vec3, Quat]) -> tuple[float, float]:
    """Translation (m) and rotation angle (rad) between two poses."""
    (pa, qa), (pb, qb) = a, b
    dw, dx, dy, dz = quat_multiply(quat_conjugate(qa), qb)
    return math.dist(pa, pb), 2.0 * math.atan2(math.sqrt(dx * dx + dy * dy + dz * dz), abs(dw))
