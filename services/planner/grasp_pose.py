"""The grasp of the paper's Fig. 2(j) as a TCP pose, width and opening.

TCP frame (docs/DESIGN.md): origin between the pads at the middle of their length, z = approach (from
the hand toward the object), y = closing, x = y x z. Here z is the object frame's Z (from the
sensor side into the object), y is perpendicular to the mean direction of the two fitted sides in
XOY (object X when the sides are parallel to Y), and the origin sits at the rectangle's centre,
deep enough along z that the pads cover the contact line (Z1 + Z2) / 2 of step G.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.common.geometry import make_transform
from zgrasp.services.planner.arrays import cross3
from zgrasp.services.planner.balance import SearchCurve
from zgrasp.services.planner.frames import ObjectFrame
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.zone import Zone


@dataclass(frozen=True)
class GraspGeometry:
    """Where the pads close in the object frame: centre (x, y) (m), closing direction, width, opening."""

    centre_xy: np.ndarray
    closing_xy: np.ndarray     # unit, perpendicular to the sides' mean direction
    width_m: float             # distance between the fitted sides at the centre, across them
    max_span_m: float          # widest scan line of the rectangle, across the sides
    opening_m: float


def grasp_geometry(curve: SearchCurve, i: int, zone: Zone, params: PlannerParams) -> GraspGeometry:
    """Centre, closing direction and width of rectangle ``i``; opening = widest span + clearance, capped."""
    theta = curve.side_angle(i)
    closing = np.array([np.cos(theta), -np.sin(theta)])
    y_c = float(curve.y_centre[i])
    x_l, x_r = float(curve.x_left(i, y_c)), float(curve.x_right(i, y_c))
    lines = slice(curve.start[i], curve.start[i] + curve.lines_per_rectangle)
    span = float(np.max(zone.width[lines])) * np.cos(theta)
    opening = min(span + 2.0 * params.finger_clearance_m, params.max_opening_m)
    return GraspGeometry(np.array([0.5 * (x_l + x_r), y_c]), closing, (x_r - x_l) * np.cos(theta), span, opening)


def opened_toward_far_side(geometry: GraspGeometry, closing_along_view: float, max_opening_m: float,
                           share: float) -> GraspGeometry | None:
    """``geometry`` with only its far pad opened wider: the pad on the side away from the camera
    moves out by ``share`` of the slack (``max_opening_m`` less the opening, m) times
    ``|closing_along_view|`` (the closing direction's part along the view across the table, signed
    toward the far side when positive), and the centre by half that, so the near pad stays where
    it was. The far side is the modelled, unseen one: a blob seen from low ends well beyond the back
    the model gives it, and the far finger came down into it. None when nothing moves."""
    extra = share * (max_opening_m - geometry.opening_m) * abs(closing_along_view)
    if extra <= 0.0:
        return None
    centre = geometry.centre_xy + np.sign(closing_along_view) * 0.5 * extra * geometry.closing_xy
    return GraspGeometry(centre, geometry.closing_xy, geometry.width_m, geometry.max_span_m, geometry.opening_m + extra)


def tcp_rotation(frame: ObjectFrame, closing_xy: np.ndarray) -> np.ndarray:
    """World rotation of the TCP: z = object Z (approach), y = closing direction, x = y x z."""
    z = frame.rotation[:, 2]
    y = frame.rotation[:, :2] @ closing_xy
    return np.column_stack([cross3(y, z), y, z])


def depth_candidates(contact_z: float, params: PlannerParams) -> np.ndarray:
    """TCP depths (object Z, m) to try, deepest first, all keeping the contact line inside the pads.

    Preferred: the pads' centre ``pad_past_contact_m`` past the contact line; shallowest: the
    contact line ``pad_contact_margin_m`` inside the pads' far end.
    """
    half = 0.5 * params.gripper.pad_length_m
    deepest = contact_z + min(params.pad_past_contact_m, half - params.pad_contact_margin_m)
    shallowest = contact_z - half + params.pad_contact_margin_m
    if deepest <= shallowest:
        return np.array([contact_z])
    return np.linspace(deepest, shallowest, params.depth_samples)


def tcp_pose(frame: ObjectFrame, geometry: GraspGeometry, depth_z: float, rotation: np.ndarray | None = None
             ) -> np.ndarray:
    """``T_world_tcp`` for the grasp ``geometry`` with the TCP at object-frame depth ``depth_z``;
    ``rotation``: the grasp's :func:`tcp_rotation` when the caller has it (it does not depend on depth)."""
    origin_object = np.array([geometry.centre_xy[0], geometry.centre_xy[1], depth_z])
    rotation = tcp_rotation(frame, geometry.closing_xy) if rotation is None else rotation
    return make_transform(rotation, frame.to_world(origin_object[None])[0])
