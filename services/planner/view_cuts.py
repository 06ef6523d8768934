"""Where one view cut the object off, for the ``multi_approach`` planner: the image's border and the
sensor's minimum range (:mod:`zgrasp.services.planner.field_of_view` holds the geometry).

Made once per plan from the cloud and step A's object pixels, then asked of each grasp: whether its
open hand reaches where the object may run on unseen, and how far back the first next view should
look again from the same side. Pure numpy (scipy's KD-tree for the rim's rays).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from zgrasp.common.geometry import invert_transform, transform_points
from zgrasp.services.planner.collision import box_corners, box_grid, gripper_boxes
from zgrasp.services.planner.field_of_view import (
    beyond_border_spans,
    border_spans,
    facing_up_share,
    near_range_rim,
    near_the_rim,
    pinhole,
    pixels_at_border,
    rays,
    seen_past,
)
from zgrasp.services.planner.frames import to_world
from zgrasp.services.planner.params import PlannerParams


@dataclass(frozen=True)
class BorderCut:
    """The object's pixels touch the image's border: the pinhole, the image's shape and the
    object's spans along its sides (:func:`zgrasp.services.planner.field_of_view.border_spans`)."""

    camera: np.ndarray
    shape: tuple[int, int]
    spans: np.ndarray


@dataclass(frozen=True)
class NearRangeCut:
    """The object reaches the sensor's minimum range on a wall: a KD-tree of its rim's rays, and the
    pinhole and depth image of an organised cloud (None for an unorganised one)."""

    rim_rays: cKDTree
    camera: np.ndarray | None
    depth: np.ndarray | None


def border_cut(points: np.ndarray, object_index: np.ndarray, params: PlannerParams) -> BorderCut | None:
    """The :class:`BorderCut` when the object's pixels (flat ``object_index`` into the organised
    ``points``) touch the image's border (``view_border_min_pixels`` within ``view_border_margin_px``);
    None otherwise, or for an unorganised cloud."""
    p = params
    if points.ndim != 3 or p.view_border_min_pixels <= 0:
        return None
    shape = points.shape[:2]
    if pixels_at_border(object_index, shape, p.view_border_margin_px) < p.view_border_min_pixels:
        return None
    return BorderCut(pinhole(points), shape, border_spans(object_index, shape, p.view_border_margin_px))


Normals = Callable[[np.ndarray], np.ndarray]   # (N, 3) world points -> (N, 3) unit surface normals there


def near_range_cut(points: np.ndarray, object_index: np.ndarray, T_world_sensor: np.ndarray, normals_at: Normals,
                   up: np.ndarray, params: PlannerParams, camera: np.ndarray | None = None) -> NearRangeCut | None:
    """The :class:`NearRangeCut` when ``near_range_min_points`` or more of the object's points lie on
    the rim at the sensor's minimum range and the rim is not a top face (its surface normals, from
    ``normals_at`` (world points -> unit normals), facing ``up`` less often than
    ``near_range_top_face_share``: a top face goes on level beyond the range); None otherwise.
    ``camera``: the organised cloud's pinhole when made already."""
    p = params
    if p.near_range_min_points <= 0:
        return None
    rim = near_range_rim(points.reshape(-1, 3)[object_index].astype(float), p.sensor_min_range_m, p.near_range_band_m)
    if len(rim) < p.near_range_min_points:
        return None
    rim_world = to_world(rim[::max(1, len(rim) // p.near_range_max_normals)], T_world_sensor)
    if facing_up_share(normals_at(rim_world), up, p.near_range_top_face_min_cos) >= p.near_range_top_face_share:
        return None
    if points.ndim != 3:
        return NearRangeCut(cKDTree(rays(rim)), None, None)
    return NearRangeCut(cKDTree(rays(rim)), pinhole(points) if camera is None else camera, points[..., 2])


@dataclass(frozen=True)
class ViewCuts:
    """What one view cut off (either may be None) and the sensor pose it was seen from."""

    border: BorderCut | None
    near_range: NearRangeCut | None
    T_world_sensor: np.ndarray

    def recentre_back_off_m(self, params: PlannerParams) -> float:
        """How much farther back (m) the first next view looks again from the same side: the object
        runs on beyond the image's border (``view_recentre_back_off_m``) or nearer than the sensor's
        range (``near_range_back_off_m``), the larger of the two when both; 0 when neither."""
        return max(params.view_recentre_back_off_m if self.border is not None else 0.0,
                   params.near_range_back_off_m if self.near_range is not None else 0.0)

    def sensor_from_tcp(self, T_world_tcp: np.ndarray) -> np.ndarray:
        """The TCP pose in the sensor frame of the view."""
        return invert_transform(self.T_world_sensor) @ T_world_tcp

    def fingers_beyond_border(self, T_world_tcp: np.ndarray, opening_m: float, params: PlannerParams) -> bool:
        """Whether the object runs out of the image and an open finger of the grasp lies beyond the
        image's border next to it, where the camera could not see what the finger would close on."""
        if self.border is None:
            return False
        fingers = box_corners(gripper_boxes(params.gripper, opening_m)[:2]).reshape(-1, 3)
        fingers_sensor = transform_points(self.sensor_from_tcp(T_world_tcp), fingers)
        b = self.border
        return beyond_border_spans(b.camera, b.shape, b.spans, params.view_border_pad_px, fingers_sensor)

    def hand_nearer_than_range(self, T_world_tcp: np.ndarray, opening_m: float, params: PlannerParams) -> bool:
        """Whether the object runs nearer than the sensor's minimum range and a part of the open hand
        lies nearer than the range next to the rim, where the object may go on unseen (in an
        organised cloud, not where the sensor saw past it)."""
        cut, p = self.near_range, params
        if cut is None:
            return False
        hand = np.concatenate([box_grid(box, p.near_range_pad_m) for box in gripper_boxes(p.gripper, opening_m)])
        hand_sensor = transform_points(self.sensor_from_tcp(T_world_tcp), hand)
        unseen = near_the_rim(cut.rim_rays, p.sensor_min_range_m, p.near_range_band_m, p.near_range_pad_m, hand_sensor)
        if cut.camera is not None and unseen.any():
            unseen &= ~seen_past(cut.camera, cut.depth, hand_sensor)
        return bool(unseen.any())


def view_cuts(points: np.ndarray, object_index: np.ndarray, T_world_sensor: np.ndarray, normals_at: Normals,
              up: np.ndarray, params: PlannerParams) -> ViewCuts:
    """Both cuts of one view (:func:`border_cut`, :func:`near_range_cut`)."""
    border = border_cut(points, object_index, params)
    near = near_range_cut(points, object_index, T_world_sensor, normals_at, up, params,
                          None if border is None else border.camera)
    return ViewCuts(border, near, np.asarray(T_world_sensor, float))
