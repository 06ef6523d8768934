"""Shared fixtures and oracles for the planner tests (nothing mocked: real ray-cast clouds)."""

from __future__ import annotations

import numpy as np

from . import scenes as S

TABLE_HEIGHT = 0.75


def hand_sample_points(T_world_tcp: np.ndarray, opening: float, spec, approach: float = 0.10,
                       step: float = 0.002) -> np.ndarray:
    """World points filling the open hand (fingers + palm, per docs/DESIGN.md) at the grasp and along a
    straight approach of ``approach`` along TCP z: the tests' own model of the gripper."""
    half = opening / 2
    palm_face = -(spec.pad_length_m / 2 + spec.palm_gap_m)
    boxes = [  # (x range, y range, z range) in the TCP frame
        ((-spec.pad_width_m / 2, spec.pad_width_m / 2), (half, half + spec.finger_thickness_m),
         (palm_face, spec.pad_length_m / 2)),
        ((-spec.pad_width_m / 2, spec.pad_width_m / 2), (-half - spec.finger_thickness_m, -half),
         (palm_face, spec.pad_length_m / 2)),
        ((-spec.palm_size_x_m / 2, spec.palm_size_x_m / 2), (-spec.palm_size_y_m / 2, spec.palm_size_y_m / 2),
         (palm_face - spec.palm_size_z_m, palm_face)),
    ]
    pts = []
    for (x0, x1), (y0, y1), (z0, z1) in boxes:
        g = np.meshgrid(*(np.linspace(a, b, max(2, int(np.ceil((b - a) / step)) + 1))
                          for a, b in ((x0, x1), (y0, y1), (z0 - approach, z1))), indexing="ij")
        pts.append(np.stack(g, axis=-1).reshape(-1, 3))
    local = np.concatenate(pts)
    return local @ T_world_tcp[:3, :3].T + T_world_tcp[:3, 3]


def hand_boxes_tcp(opening: float, spec, approach: float = 0.10) -> list[tuple[np.ndarray, np.ndarray]]:
    """(lo, hi) corners in the TCP frame of the fingers and palm, swept back along the approach."""
    half, palm_face = opening / 2, -(spec.pad_length_m / 2 + spec.palm_gap_m)
    px, tip, t = spec.pad_width_m / 2, spec.pad_length_m / 2, spec.finger_thickness_m
    return [(np.array([-px, half, palm_face - approach]), np.array([px, half + t, tip])),
            (np.array([-px, -half - t, palm_face - approach]), np.array([px, -half, tip])),
            (np.array([-spec.palm_size_x_m / 2, -spec.palm_size_y_m / 2, palm_face - spec.palm_size_z_m - approach]),
             np.array([spec.palm_size_x_m / 2, spec.palm_size_y_m / 2, palm_face]))]


def observed_points_in_hand(result, points_sensor: np.ndarray, spec, scene: S.Scene) -> int:
    """Observed object points (within 5 mm of a true surface, 3 sigma of depth noise at 0.5 m: the generator's stray points are
    noise, not observations) inside the open hand or its approach."""
    T_ws, g = result.trace.T_world_sensor, result.grasp
    flat = points_sensor.reshape(-1, 3)
    flat = flat[np.isfinite(flat).all(axis=1)]
    world = flat @ T_ws[:3, :3].T + T_ws[:3, 3]
    world = world[world[:, 2] > scene.table_height_m + 0.01]
    world = world[S.distance_to_surface(scene.objects, world) < 0.005]
    local = (world - g.T_world_tcp[:3, 3]) @ g.T_world_tcp[:3, :3]
    return int(sum(np.all((local >= lo) & (local <= hi), axis=1).sum() for lo, hi in hand_boxes_tcp(g.opening_m, spec)))


def assert_grasp_collision_free(result, scene: S.Scene, spec, points_sensor: np.ndarray | None = None) -> None:
    """The chosen hand (and its approach) is above the true table and outside every true object,
    and (given the cloud) touches no observed point."""
    g = result.grasp
    assert g is not None, result.reason
    hand = hand_sample_points(g.T_world_tcp, g.opening_m, spec)
    assert hand[:, 2].min() > scene.table_height_m, f"hand {scene.table_height_m - hand[:, 2].min():.4f} m into table"
    inside = S.occupancy(scene.objects, hand)
    assert not inside.any(), f"{inside.sum()} hand samples inside an object"
    if points_sensor is not None:
        hits = observed_points_in_hand(result, points_sensor, spec, scene)
        assert hits == 0, f"{hits} observed points inside the hand"


def render(scene: S.Scene, T: np.ndarray, seed: int = 0, noise: S.Noise | None = None):
    return S.render(scene, T, S.Noise() if noise is None else noise, seed=seed)


def tcp_axes(result):
    T = result.grasp.T_world_tcp
    return T[:3, 3], T[:3, 0], T[:3, 1], T[:3, 2]
