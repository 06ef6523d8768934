"""Collision check of a grasp against what the cloud shows: the table plane and the observed points.

The hand is three boxes in the TCP frame built from the one gripper spec: two fingers (pad plus
finger, from the palm's near face to the pad tips, just outside the opening) and the palm. The
straight approach along TCP z is a pure translation along the boxes' own z, so its swept volume
is each box stretched back by the approach distance; a box is above the table plane when all its
corners are (the plane is flat and the boxes convex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.common.gripper import GripperSpec
from zgrasp.services.planner.plane import Plane

BOX_NAMES = ("finger_minus_y", "finger_plus_y", "palm")


@dataclass(frozen=True)
class CollisionReport:
    """Outcome of one check: observed points inside the hand, the table gap (m), and the verdict."""

    points_inside: int
    table_gap_m: float        # least height of a hand corner above the table, minus the clearance

    @property
    def free(self) -> bool:
        return self.points_inside == 0 and self.table_gap_m >= 0.0

    @property
    def reason(self) -> str:
        if self.free:
            return "collision-free"
        if self.points_inside:
            return f"{self.points_inside} observed points inside the hand"
        return f"hand {-self.table_gap_m * 1000:.1f} mm too close to the table"


def gripper_boxes(spec: GripperSpec, opening_m: float) -> np.ndarray:
    """(3, 2, 3) boxes [min corner, max corner] in the TCP frame: finger at -y, finger at +y, palm."""
    half_open = 0.5 * opening_m
    pad_x, palm_face = 0.5 * spec.pad_width_m, spec.palm_near_face_z_m
    tip = 0.5 * spec.pad_length_m
    t = spec.finger_thickness_m
    return np.array([
        [[-pad_x, -half_open - t, palm_face], [pad_x, -half_open, tip]],
        [[-pad_x, half_open, palm_face], [pad_x, half_open + t, tip]],
        [[-0.5 * spec.palm_size_x_m, -0.5 * spec.palm_size_y_m, palm_face - spec.palm_size_z_m],
         [0.5 * spec.palm_size_x_m, 0.5 * spec.palm_size_y_m, palm_face]],
    ])


def closing_box(spec: GripperSpec, opening_m: float) -> np.ndarray:
    """(2, 3) box [min corner, max corner] in the TCP frame that the pads sweep as they close from
    ``opening_m``: the pads' width (x) and length (z), between the open pads (y)."""
    half = np.array([0.5 * spec.pad_width_m, 0.5 * opening_m, 0.5 * spec.pad_length_m])
    return np.stack([-half, half])


def points_between_pads(points_world: np.ndarray, T_world_tcp: np.ndarray, spec: GripperSpec,
                        opening_m: float) -> int:
    """How many of ``points_world`` (the object's observed and modelled surface, m) lie where the
    pads close (:func:`closing_box`). A projection along a tilted approach merges heights: its
    contour can show width at the TCP where, in 3D, a neck leaves the pads nothing to close on."""
    box = closing_box(spec, opening_m)
    return int(_inside(tcp_rows(T_world_tcp, points_world).T, box[0], box[1]).sum())


def swept_boxes(boxes: np.ndarray, approach_m: float) -> np.ndarray:
    """The boxes' volume swept by a straight approach of ``approach_m`` along TCP +z."""
    swept = boxes.copy()
    swept[:, 0, 2] -= approach_m
    return swept


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(B, 8, 3) corners of axis-aligned boxes ``(B, 2, 3)``."""
    pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.stack([boxes[:, pick[:, 0], 0], boxes[:, pick[:, 1], 1], boxes[:, pick[:, 2], 2]], axis=-1)


def box_grid(box: np.ndarray, spacing_m: float) -> np.ndarray:
    """(N, 3) points of a grid over the axis-aligned ``box`` ((2, 3) min and max corner), corners
    included, at most ``spacing_m`` (m) apart along each axis."""
    lo, hi = box
    counts = np.maximum(2, np.ceil((hi - lo) / spacing_m).astype(int) + 1)
    axes = [np.linspace(lo[k], hi[k], counts[k]) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def points_inside_boxes(points: np.ndarray, boxes: np.ndarray, margin_m: float) -> np.ndarray:
    """Mask of ``(N, 3)`` points inside any box grown by ``margin_m`` (same frame as the boxes)."""
    inside = np.zeros(len(points), bool)
    for lo, hi in boxes:
        inside |= _inside(points, lo - margin_m, hi + margin_m)
    return inside


def _inside(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])


def tcp_rows(T_world_tcp: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    """(3, N) rows x, y, z of ``points_world`` ((N, 3), m) in the TCP frame of ``T_world_tcp``: one
    3x3 by 3xN product (half the time of the N x 3 one), each coordinate a contiguous row."""
    R = T_world_tcp[:3, :3]
    return R.T @ points_world.T - (T_world_tcp[:3, 3] @ R)[:, None]


def hand_collisions(T_world_tcp: np.ndarray, backoffs_m: np.ndarray, obstacles_world: np.ndarray,
                    table_world: Plane, spec: GripperSpec, opening_m: float, approach_m: float,
                    point_margin_m: float, table_clearance_m: float) -> list[CollisionReport]:
    """One report per TCP pose ``T_world_tcp`` moved back along its z by each of ``backoffs_m``.

    The open hand and its straight approach are checked against the observed points (inside a
    box grown by ``point_margin_m``) and the table plane (every corner ``table_clearance_m`` above).
    Moving the hand back by d shifts the points' TCP-frame z by +d, so all depths share one transform.
    """
    boxes = swept_boxes(gripper_boxes(spec, opening_m), approach_m)
    backoffs = np.asarray(backoffs_m, float)
    x, y, z = tcp_rows(T_world_tcp, obstacles_world)
    hits = np.zeros(len(backoffs), np.int64)
    for (x0, y0, z0), (x1, y1, z1) in (boxes + np.array([-point_margin_m, point_margin_m])[:, None]).tolist():
        shifted = z[(x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)][None, :] + backoffs[:, None]
        hits += np.count_nonzero((shifted >= z0) & (shifted <= z1), axis=1)
    climb = float(table_world.normal @ T_world_tcp[:3, 2])    # height change per metre along TCP z
    gaps = lowest_above_table(T_world_tcp, boxes, spec, approach_m, table_world) - backoffs * climb - table_clearance_m
    return [CollisionReport(int(h), float(g)) for h, g in zip(hits, gaps)]


def finger_capsule_points(spec: GripperSpec, approach_m: float) -> np.ndarray:
    """(4, 3) TCP-frame end points of the fingers' capsule axes (the arm's model, at the widest
    opening: ``GripperSpec.finger_capsules``) with the tips also swept back by the approach."""
    ends = np.array(spec.finger_capsules(), float).reshape(-1, 3)
    return np.concatenate([ends, ends - np.array([0.0, 0.0, approach_m])])


def lowest_above_table(T_world_tcp: np.ndarray, boxes: np.ndarray, spec: GripperSpec, approach_m: float,
                       table_world: Plane) -> float:
    """Least height (m) above the table of the hand at ``T_world_tcp``: the corners of its boxes
    and the fingers as the arm checks them (capsules at the widest opening), so a grasp the planner
    keeps clear of the table is one the arm does not refuse for the same clearance. Heights are
    taken along the table's normal turned into the TCP frame (one product per point set)."""
    up_tcp = T_world_tcp[:3, :3].T @ table_world.normal
    tcp_height = float(table_world.normal @ T_world_tcp[:3, 3]) + table_world.offset
    corners = float(np.min(box_corners(boxes).reshape(-1, 3) @ up_tcp))
    capsule = float(np.min(finger_capsule_points(spec, approach_m) @ up_tcp)) - spec.finger_capsule_radius_m
    return tcp_height + min(corners, capsule)


def check_grasp(T_world_tcp: np.ndarray, obstacles_world: np.ndarray, table_world: Plane, spec: GripperSpec,
                opening_m: float, approach_m: float, point_margin_m: float, table_clearance_m: float) -> CollisionReport:
    """Collision of the open hand at ``T_world_tcp`` and along its approach with points and table."""
    return hand_collisions(T_world_tcp, np.zeros(1), obstacles_world, table_world, spec, opening_m, approach_m,
                           point_margin_m, table_clearance_m)[0]


def occlusion_shadow(points: np.ndarray, sensor_position: np.ndarray, depth_m: float, samples: int) -> np.ndarray:
    """Points standing for the unseen space behind ``points``: each pushed away from the sensor
    along its ray by ``depth_m * k / samples`` for k = 1..samples (same frame as the inputs)."""
    if samples == 0 or depth_m == 0 or len(points) == 0:
        return np.zeros((0, 3))
    rays = points - sensor_position
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    steps = depth_m * np.arange(1, samples + 1) / samples
    return (points[None] + steps[:, None, None] * rays[None]).reshape(-1, 3)


def near_points(points: np.ndarray, centre: np.ndarray, radius_m: float) -> np.ndarray:
    """The points within ``radius_m`` of ``centre`` (to check only what the hand can reach)."""
    return points[np.einsum("ij,ij->i", points - centre, points - centre) <= radius_m * radius_m]


def hand_half_extents_m(spec: GripperSpec, opening_m: float) -> tuple[float, float]:
    """Half extents (m) of the open hand along TCP x (pad width) and TCP y (closing)."""
    boxes = gripper_boxes(spec, opening_m)
    return float(np.abs(boxes[:, :, 0]).max()), float(np.abs(boxes[:, :, 1]).max())


def hand_reach_m(spec: GripperSpec, opening_m: float, approach_m: float) -> float:
    """Radius around the TCP that contains the hand and its approach (m)."""
    boxes = swept_boxes(gripper_boxes(spec, opening_m), approach_m)
    return float(np.max(np.linalg.norm(box_corners(boxes).reshape(-1, 3), axis=1)))
