"""Ray-cast test clouds: known shapes on a table seen by a wrist camera, with Kinect-like noise.

Independent of the planner's code (own camera pose maths), so it can serve as the tests' oracle.
The camera is 640x480 with a ~60 degree horizontal field of view, optical frame z forward, x right,
y down; clouds come back as ``points (H, W, 3) float32`` in that frame (NaN where no return) with
``T_world_sensor``. Noise: axial sigma(z) = k z^2 (Kinect-class), random dropout, dropout at
grazing incidence, and a few stray points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
import trimesh

WIDTH, HEIGHT, HFOV_DEG = 640, 480, 60.0
TABLE_SIZE = (1.4, 1.0, 0.04)


@dataclass(frozen=True)
class Noise:
    """Sensor imperfections: axial noise sigma = k z^2 (m), dropout share, grazing limit, stray points."""

    sigma_at_1m_m: float = 0.006          # 1.5 mm at 0.5 m
    dropout: float = 0.02
    grazing_cos: float = 0.08             # rays meeting a surface more obliquely than this return nothing
    stray_points: int = 40

    @classmethod
    def none(cls) -> "Noise":
        return cls(0.0, 0.0, 0.0, 0)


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


# --------------------------------------------------------------------------- camera

def look_at_optical(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """T_world_sensor of an optical frame (z forward, x right, y down) at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return pose(np.column_stack([x, y, z]), eye)


def orbit_pose(target, distance: float, elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Camera at ``distance`` from ``target``, ``elevation`` above the horizon, from ``azimuth`` (deg,
    0 = camera on the -y side looking toward +y)."""
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    offset = distance * np.array([np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)])
    return look_at_optical(np.asarray(target, float) + offset, target)


def pixel_rays(width=WIDTH, height=HEIGHT, hfov_deg=HFOV_DEG) -> np.ndarray:
    """(H, W, 3) ray directions in the optical frame with unit z (so depth = ray parameter)."""
    f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([(u - width / 2) / f, (v - height / 2) / f, np.ones_like(u)], axis=-1)


def render(scene: Scene, T_world_sensor: np.ndarray, noise: Noise = Noise(), seed: int = 0,
           width=WIDTH, height=HEIGHT, hfov_deg=HFOV_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast ``scene`` from ``T_world_sensor``: ``(points (H, W, 3) float32, T_world_sensor)``."""
    rng = np.random.default_rng(seed)
    rc = o3d.t.geometry.RaycastingScene()
    for mesh in scene.meshes():
        rc.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                         o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    dirs = pixel_rays(width, height, hfov_deg)
    R, t = T_world_sensor[:3, :3], T_world_sensor[:3, 3]
    world_dirs = dirs @ R.T
    rays = np.concatenate([np.broadcast_to(t, world_dirs.shape), world_dirs], axis=-1).astype(np.float32)
    hit = rc.cast_rays(o3d.core.Tensor(rays))
    depth = hit["t_hit"].numpy().astype(np.float64)
    normals = hit["primitive_normals"].numpy()
    depth[~np.isfinite(depth)] = np.nan
    unit = world_dirs / np.linalg.norm(world_dirs, axis=-1, keepdims=True)
    cos = np.abs(np.einsum("hwk,hwk->hw", unit, normals))
    drop = (rng.random(depth.shape) < noise.dropout) | (cos < noise.grazing_cos)
    depth = depth + rng.normal(size=depth.shape) * noise.sigma_at_1m_m * depth ** 2
    depth[drop] = np.nan
    if noise.stray_points:
        idx = rng.integers(0, depth.size, noise.stray_points)
        flat = depth.reshape(-1)
        finite = np.isfinite(flat[idx])
        flat[idx[finite]] *= rng.uniform(0.5, 1.0, finite.sum())
    points = (dirs * depth[..., None]).astype(np.float32)
    return points, T_world_sensor.copy()


def occupancy(meshes: list[trimesh.Trimesh], query_world: np.ndarray) -> np.ndarray:
    """Which ``(N, 3)`` world points lie inside any of the meshes (each connected part watertight)."""
    inside = np.zeros(len(query_world), bool)
    parts = [part for mesh in meshes for part in mesh.split(only_watertight=False)]
    for mesh in parts:
        rc = o3d.t.geometry.RaycastingScene()
        rc.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                         o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
        occ = rc.compute_occupancy(o3d.core.Tensor(query_world.astype(np.float32)), nsamples=3).numpy()
        inside |= occ > 0.5
    return inside


def distance_to_surface(meshes: list[trimesh.Trimesh], query_world: np.ndarray) -> np.ndarray:
    """Distance (m) from each ``(N, 3)`` world point to the nearest surface of ``meshes``."""
    rc = o3d.t.geometry.RaycastingScene()
    for mesh in meshes:
        rc.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                         o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    if len(query_world) == 0:
        return np.zeros(0)
    return rc.compute_distance(o3d.core.Tensor(query_world.astype(np.float32))).numpy()
