"""The grasp verdict from physics: after close, lift and a hold, is the object held?

Held means all three: the object is off the table (raised more than ``min_lift_m`` above the pose it
rested in), it is between the fingers (each finger touches it, at a contact inside the pad region
in the TCP frame), and it moved with the hand (its pose relative to the TCP drifted less than
``verdict_max_slip_m`` and ``verdict_max_rotation_deg`` over the hold). Pure numpy: the world
collects a :class:`HoldRecord`, :func:`judge` decides.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zgrasp.common.gripper import GripperSpec
from zgrasp.common.messages import Verdict
from zgrasp.services.sim.params import SimParams


@dataclass
class HoldRecord:
    """What the world measured over the hold (TCP frame: z approach, y closing)."""

    rest_z_m: float  # object frame origin height when it rested after the reset
    z_m: float  # ... at the end of the hold
    slip_m: float  # largest drift of the object's position in the TCP frame during the hold
    rotation_rad: float  # largest drift of its orientation in the TCP frame
    width_m: float  # gripper opening at the end
    contacts_left: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # TCP-frame contact points
    contacts_right: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _on_pads(points: np.ndarray, gripper: GripperSpec, margin: float) -> bool:
    if len(points) == 0:
        return False
    inside = ((np.abs(points[:, 0]) <= gripper.pad_width_m / 2 + margin)
              & (np.abs(points[:, 2]) <= gripper.pad_length_m / 2 + margin))
    return bool(np.any(inside))


def judge(rec: HoldRecord, params: SimParams, gripper: GripperSpec, min_lift_m: float) -> Verdict:
    lift = rec.z_m - rec.rest_z_m
    left = _on_pads(rec.contacts_left, gripper, params.verdict_pad_margin_m)
    right = _on_pads(rec.contacts_right, gripper, params.verdict_pad_margin_m)
    between = left and right and rec.width_m >= params.gripper_min_object_width_m
    max_rot = np.deg2rad(params.verdict_max_rotation_deg)
    moved = rec.slip_m <= params.verdict_max_slip_m and rec.rotation_rad <= max_rot
    lifted = lift > min_lift_m
    if rec.z_m < params.off_table_height_m:
        reason = f"object fell off the table (z = {rec.z_m:.3f} m)"
    elif rec.width_m < params.gripper_min_object_width_m:
        reason = f"gripper closed on nothing (width {rec.width_m * 1000:.1f} mm)"
    elif not lifted:
        reason = f"object not lifted: {lift:.3f} m above its rest pose, needs > {min_lift_m:.3f} m"
    elif not between:
        reason = f"object not between the pads (left pad contact: {left}, right pad contact: {right})"
    elif not moved:
        reason = (f"object moved in the hand during the hold: slip {rec.slip_m * 1000:.1f} mm "
                  f"(max {params.verdict_max_slip_m * 1000:.1f}), rotation {np.rad2deg(rec.rotation_rad):.1f} deg "
                  f"(max {params.verdict_max_rotation_deg:.1f})")
    else:
        reason = (f"held: lifted {lift:.3f} m, width {rec.width_m * 1000:.1f} mm, slip {rec.slip_m * 1000:.2f} mm, "
                  f"rotation {np.rad2deg(rec.rotation_rad):.2f} deg")
    return Verdict(held=bool(lifted and between and moved), reason=reason, object_height_m=float(lift),
                   between_fingers=bool(between), moved_with_hand=bool(moved), slip_m=float(max(rec.slip_m, 0.0)))
