"""Ray-cast depth clouds of true meshes: the tests' scenes and the planner-only evaluator share it.

Independent of the planner's code (own camera pose maths), so it can serve as an oracle. The
camera is 640x480 with a 60 degree horizontal field of view, optical frame z forward, x right,
y down; clouds come back as ``points (H, W, 3) float32`` in that frame (NaN where no return) with
``T_world_sensor``. Two noise models:

- :class:`Noise` (``render``): axial sigma(z) = k z^2 (Kinect-class), random dropout, dropout at
  grazing incidence and a few stray points — the planner tests' clouds;
- the sim's own model (``render_sim_like``): the true optical z goes through
  ``zgrasp.services.sim.depth.apply_noise`` (Nguyen et al. 2012, disparity quantisation, edge and grazing
  dropout, sensor range), so offline clouds read like the wrist camera's.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

WIDTH, HEIGHT, HFOV_DEG = 640, 480, 60.0


@dataclass(frozen=True)
class Noise:
    """Sensor imperfections: axial noise sigma = k z^2 (m), dropout share, grazing limit, stray points."""

    sigma_at_1m_m: float = 0.006          # 1.5 mm at 0.5 m
    dropout: float = 0.02
    grazing_cos: float = 0.08             # rays meeting a surface more obliquely than this return nothing
    stray_points: int = 40

    @classmethod
    def none(cls) -> Noise:
        return cls(0.0, 0.0, 0.0, 0)


# --------------------------------------------------------------------------- camera poses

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
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.column_stack([x, y, z]), eye
    return T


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


# --------------------------------------------------------------------------- ray casting

def _meshes(scene) -> list[trimesh.Trimesh]:
    """A scene with ``meshes()`` (tests' ``Scene``) or an iterable of meshes."""
    return list(scene.meshes()) if hasattr(scene, "meshes") else list(scene)


def _raycasting_scene(meshes: Iterable[trimesh.Trimesh]) -> o3d.t.geometry.RaycastingScene:
    rc = o3d.t.geometry.RaycastingScene()
    for mesh in meshes:
        rc.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                         o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    return rc


def cast_depth(scene, T_world_sensor: np.ndarray, width=WIDTH, height=HEIGHT, hfov_deg=HFOV_DEG
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """True optical-frame depth ``(H, W)`` (NaN = no hit), the optical rays, their world directions
    and the hit triangles' world normals."""
    rc = _raycasting_scene(_meshes(scene))
    dirs = pixel_rays(width, height, hfov_deg)
    R, t = T_world_sensor[:3, :3], T_world_sensor[:3, 3]
    world_dirs = dirs @ R.T
    rays = np.concatenate([np.broadcast_to(t, world_dirs.shape), world_dirs], axis=-1).astype(np.float32)
    hit = rc.cast_rays(o3d.core.Tensor(rays))
    depth = hit["t_hit"].numpy().astype(np.float64)
    depth[~np.isfinite(depth)] = np.nan
    return depth, dirs, world_dirs, hit["primitive_normals"].numpy()


def render(scene, T_world_sensor: np.ndarray, noise: Noise = Noise(), seed: int = 0,
           width=WIDTH, height=HEIGHT, hfov_deg=HFOV_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast ``scene`` from ``T_world_sensor`` with :class:`Noise`: ``(points (H, W, 3) float32, T_world_sensor)``."""
    rng = np.random.default_rng(seed)
    depth, dirs, world_dirs, normals = cast_depth(scene, T_world_sensor, width, height, hfov_deg)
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


def render_sim_like(scene, T_world_sensor: np.ndarray, sim_params, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast ``scene`` with the sim camera's intrinsics and noise model (``zgrasp.services.sim.depth``):
    ``(points (H, W, 3) float32, T_world_sensor)`` in the optical frame, NaN where no return."""
    from zgrasp.services.sim.depth import apply_noise  # numpy only; the sim's one noise model

    p = sim_params
    depth, dirs, _, _ = cast_depth(scene, T_world_sensor, p.camera_width_px, p.camera_height_px, p.camera_hfov_deg)
    z = apply_noise(depth, p, np.random.default_rng(seed))
    return (dirs * z[..., None]).astype(np.float32), T_world_sensor.copy()


def occupancy(meshes: list[trimesh.Trimesh], query_world: np.ndarray) -> np.ndarray:
    """Which ``(N, 3)`` world points lie inside any of the meshes (each connected part watertight)."""
    inside = np.zeros(len(query_world), bool)
    parts = [part for mesh in meshes for part in mesh.split(only_watertight=False)]
    for mesh in parts:
        occ = _raycasting_scene([mesh]).compute_occupancy(
            o3d.core.Tensor(query_world.astype(np.float32)), nsamples=3).numpy()
        inside |= occ > 0.5
    return inside


def distance_to_surface(meshes: list[trimesh.Trimesh], query_world: np.ndarray) -> np.ndarray:
    """Distance (m) from each ``(N, 3)`` world point to the nearest surface of ``meshes``."""
    if len(query_world) == 0:
        return np.zeros(0)
    return _raycasting_scene(meshes).compute_distance(o3d.core.Tensor(query_world.astype(np.float32))).numpy()
