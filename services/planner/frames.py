"""Steps B and C of the paper: the object cloud in the world frame, then the object frame of eq. (1).

Eq. (1): origin Oc = object centre, Y = principal axis, X = OcPs x OcPp (Ps the sensor, Pp a point
on the principal axis), Z = Y x X. As printed, Z = Y x X makes (X, Y, Z) left-handed; we take
Z = X x Y so the frame is a rotation. Z then points from the sensor side into the object (the
approach direction); only Z's sign differs from the paper and no step depends on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.common.geometry import make_transform, transform_points
from zgrasp.services.planner.arrays import column_mean
from zgrasp.services.planner.params import PlannerParams


@dataclass(frozen=True)
class ObjectFrame:
    """The object frame in the world: origin Oc (m), rotation with columns X, Y, Z, and how Y was chosen."""

    origin: np.ndarray
    rotation: np.ndarray
    degenerate: bool        # the sensor lay on the principal axis; Y is the axis seen from the sensor

    @property
    def T_world_object(self) -> np.ndarray:
        """4x4 pose of the object frame in the world."""
        return make_transform(self.rotation, self.origin)

    def to_object(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``(N, 3)`` in the object frame."""
        return (points_world - self.origin) @ self.rotation

    def to_world(self, points_object: np.ndarray) -> np.ndarray:
        """Object-frame points ``(N, 3)`` in the world."""
        return points_object @ self.rotation.T + self.origin


def to_world(points_sensor: np.ndarray, T_world_sensor: np.ndarray) -> np.ndarray:
    """Step B: sensor-frame points ``(N, 3)`` in the world frame, p_w = R p_s + t."""
    return transform_points(np.asarray(T_world_sensor, float), points_sensor)


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PCA: eigenvalues (ascending, m^2) and unit eigenvectors (columns) of the covariance."""
    centred = points - column_mean(points)
    return np.linalg.eigh(centred.T @ centred / max(len(points), 1))


def axis_across_view(points: np.ndarray, view_dir: np.ndarray) -> np.ndarray:
    """Principal axis of ``points`` restricted to the plane perpendicular to ``view_dir`` (unit)."""
    centred = points - column_mean(points)
    across = centred - np.outer(centred @ view_dir, view_dir)
    return np.linalg.eigh(across.T @ across)[1][:, -1]


def orient_axis(axis: np.ndarray, up: np.ndarray, right: np.ndarray, up_min_cos: float) -> np.ndarray:
    """Sign of the principal axis: toward world up when steep, else toward the image's right."""
    reference = up if abs(axis @ up) >= up_min_cos else right
    return -axis if axis @ reference < 0 else axis


def choose_axis(points_world: np.ndarray, view_dir: np.ndarray, up: np.ndarray, params: PlannerParams
                ) -> tuple[np.ndarray, bool]:
    """The Y direction (unsigned) and whether eq. (1) was degenerate for it.

    The principal axis when the cloud is elongated (largest variance >= ``axis_min_elongation``
    times the second), else the table normal ``up``. When that direction is within
    ``degenerate_axis_rad`` of the sensor direction, the principal axis across the view ray.
    """
    variances, axes = principal_axes(points_world)
    axis = axes[:, -1] if variances[-1] >= params.axis_min_elongation * variances[-2] else up
    degenerate = np.linalg.norm(np.cross(view_dir, axis)) < np.sin(params.degenerate_axis_rad)
    return (axis_across_view(points_world, view_dir) if degenerate else axis), bool(degenerate)


def object_frame(points_world: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams,
                 up: np.ndarray | None = None) -> ObjectFrame:
    """Step C, eq. (1): Oc the centroid, Y the principal axis, X = OcPs x OcPp, Z = X x Y.

    ``up`` is the table normal (world +z when not given); it signs Y and stands in for the axis of
    a squat cloud. Degenerate case: when the sensor direction OcPs is within
    ``degenerate_axis_rad`` of the axis, X would vanish; Y is then the principal axis of the cloud
    across the view ray, which is as close to the 3-D axis as a well-defined X allows.
    """
    T = np.asarray(T_world_sensor, float)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    origin = column_mean(points_world)
    to_sensor = T[:3, 3] - origin
    view_dir = to_sensor / np.linalg.norm(to_sensor)
    axis, degenerate = choose_axis(points_world, view_dir, up, params)
    y = orient_axis(axis, up, T[:3, 0], params.axis_up_min_cos)
    x = np.cross(view_dir, y)
    x /= np.linalg.norm(x)  # x is orthogonal to y by construction
    z = np.cross(x, y)
    return ObjectFrame(origin, np.column_stack([x, y, z]), degenerate)
