"""Test scenes: known shapes on a table, ray-cast by ``zgrasp.bench.raycast`` (re-exported here).

The renderer (camera poses, ray casting, Kinect-like noise, occupancy) lives in
``zgrasp.bench.raycast`` so the tests and the planner-only evaluator share one; it is independent
of the planner's code and serves as the tests' oracle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from zgrasp.bench.raycast import (  # noqa: F401  (the renderer, shared with the offline evaluator)
    HEIGHT,
    HFOV_DEG,
    WIDTH,
    Noise,
    distance_to_surface,
    look_at_optical,
    occupancy,
    orbit_pose,
    pixel_rays,
    render,
)

TABLE_SIZE = (1.4, 1.0, 0.04)


@dataclass
class Scene:
    """Object meshes (world frame, trimesh) standing on a table whose top is at ``table_height_m``."""

    objects: list[trimesh.Trimesh]
    table_height_m: float = 0.75
    extra: list[trimesh.Trimesh] = field(default_factory=list)  # drawn but not objects (floor)

    def table_mesh(self) -> trimesh.Trimesh:
        box = trimesh.creation.box(TABLE_SIZE)
        box.apply_translation([0.0, 0.0, self.table_height_m - TABLE_SIZE[2] / 2])
        return box

    def floor_mesh(self) -> trimesh.Trimesh:
        floor = trimesh.creation.box((6.0, 6.0, 0.02))
        floor.apply_translation([0.0, 0.0, -0.01])
        return floor

    def meshes(self) -> list[trimesh.Trimesh]:
        return [self.table_mesh(), self.floor_mesh(), *self.objects, *self.extra]


# --------------------------------------------------------------------------- poses and shapes

def rot_z(yaw_rad: float) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose(R: np.ndarray = np.eye(3), t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def on_table(mesh: trimesh.Trimesh, table_height_m: float, xy=(0.0, 0.0), yaw_rad: float = 0.0,
             R: np.ndarray | None = None) -> trimesh.Trimesh:
    """Rotate ``mesh`` by ``R`` then ``yaw`` about its own origin, move that origin over ``xy`` and
    lower it until its lowest point touches the table."""
    m = mesh.copy()
    m.apply_transform(pose(rot_z(yaw_rad) @ (np.eye(3) if R is None else R)))
    m.apply_translation([xy[0], xy[1], table_height_m - m.bounds[0][2]])
    return m


def box(size) -> trimesh.Trimesh:
    return trimesh.creation.box(size)


def cylinder(radius: float, height: float) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=height, sections=96)


def revolved(profile) -> trimesh.Trimesh:
    """Solid of revolution about z from a (radius, height) profile running from the axis to the axis."""
    return trimesh.creation.revolve(np.asarray(profile, float), sections=96)


def prism(polygon_xy, height: float) -> trimesh.Trimesh:
    """A convex polygon (counter-clockwise, m) extruded straight up by ``height`` (m)."""
    poly = np.asarray(polygon_xy, float)
    n = len(poly)
    vertices = np.vstack([np.column_stack([poly, np.zeros(n)]), np.column_stack([poly, np.full(n, height)])])
    walls = [f for i in range(n) for f in ((i, (i + 1) % n, n + (i + 1) % n), (i, n + (i + 1) % n, n + i))]
    caps = [f for i in range(1, n - 1) for f in ((0, i + 1, i), (n, n + i, n + i + 1))]
    mesh = trimesh.Trimesh(vertices, np.array(walls + caps), process=True)
    mesh.fix_normals()
    return mesh


def rhombus(side: float, angle_rad: float) -> np.ndarray:
    """The corners (counter-clockwise, centred, m) of a rhombus of ``side`` with an ``angle_rad`` corner."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    corners = side * np.array([[0.0, 0.0], [1.0, 0.0], [1.0 + c, s], [c, s]])
    return corners - corners.mean(axis=0)


def cup(radius=0.036, height=0.09, wall=0.004, handle=True) -> trimesh.Trimesh:
    """An Ikea-style mug: open hollow cylinder with a ring handle on +x."""
    r, h, w = radius, height, wall
    body = revolved([(0, 0), (r, 0), (r, h), (r - w, h), (r - w, w), (0, w)])
    if not handle:
        return body
    ring = trimesh.creation.torus(0.025, 0.006, major_sections=48, minor_sections=16)
    ring.apply_transform(pose(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])[:3, :3],
                              (r + 0.012, 0.0, 0.5 * h)))
    return trimesh.util.concatenate([body, ring])


def bottle(radius=0.035, body=0.17, neck_radius=0.013, total=0.25) -> trimesh.Trimesh:
    """A bottle of revolution: body, shoulder, neck and cap."""
    shoulder = body + 0.6 * (total - body)
    return revolved([(0, 0), (radius, 0), (radius, body), (neck_radius, shoulder), (neck_radius, total - 0.005),
                     (neck_radius - 0.002, total), (0, total)])


# The paper's objects (Tables I and II), at real sizes, as they stand on a table.
def spray_bottle() -> trimesh.Trimesh:
    base = bottle(radius=0.034, body=0.16, neck_radius=0.014, total=0.21)
    head = trimesh.creation.box((0.055, 0.028, 0.05))
    head.apply_translation([0.012, 0.0, 0.235])
    nozzle = trimesh.creation.box((0.02, 0.012, 0.012))
    nozzle.apply_translation([0.047, 0.0, 0.25])
    return trimesh.util.concatenate([base, head, nozzle])


def ikea_cup() -> trimesh.Trimesh:
    return cup(radius=0.037, height=0.095)


def sport_water_bottle() -> trimesh.Trimesh:
    return revolved([(0, 0), (0.036, 0), (0.036, 0.19), (0.03, 0.205), (0.021, 0.21), (0.021, 0.24), (0, 0.24)])


def oatmeal_crisp_box() -> trimesh.Trimesh:
    return box((0.19, 0.065, 0.28))


def beer_bottle() -> trimesh.Trimesh:
    return bottle(radius=0.031, body=0.14, neck_radius=0.012, total=0.235)


def mayonnaise_jar() -> trimesh.Trimesh:
    return revolved([(0, 0), (0.038, 0), (0.038, 0.12), (0.034, 0.125), (0.034, 0.145), (0, 0.145)])


PAPER_OBJECTS = {
    "spray bottle": spray_bottle,
    "Ikea cup": ikea_cup,
    "sport water bottle": sport_water_bottle,
    "oatmeal crisp box": oatmeal_crisp_box,
    "beer bottle": beer_bottle,
    "mayonnaise jar": mayonnaise_jar,
}
